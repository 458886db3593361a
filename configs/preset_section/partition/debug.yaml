# preset=debug's partition section (configs/preset/debug.yaml).
max_depth: 2
max_leaves: 4
min_samples: 64
