# preset=debug's camera section (configs/preset/debug.yaml).
width: 32
height: 32
