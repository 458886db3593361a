# preset=fixed's partition section (configs/preset/fixed.yaml).
split_rule: box
max_depth: 6
max_leaves: 64
min_samples: 256
