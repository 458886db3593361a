# preset=adaptive's partition section (configs/preset/adaptive.yaml).
split_rule: samples
max_depth: null
max_leaves: null
min_samples: 1024
grow_data: true
