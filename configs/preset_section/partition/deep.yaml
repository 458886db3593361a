# preset=deep's partition section (configs/preset/deep.yaml).
split_rule: samples
max_depth: null
max_leaves: null
min_samples: 1024
