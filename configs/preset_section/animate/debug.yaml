# preset=debug's animate section (configs/preset/debug.yaml).
frames: 8
n: 4
reference_every: 4
reference_spp: 16
