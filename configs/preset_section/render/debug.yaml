# preset=debug's render section (configs/preset/debug.yaml).
repeats: 2
motion_frames: 3
