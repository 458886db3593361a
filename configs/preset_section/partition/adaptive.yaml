# preset=adaptive's partition section (configs/preset/adaptive.yaml).
split_rule: samples
max_depth: null
max_leaves: null
min_samples: 1024
grow_data: true
# a leaf with too few validation samples is judged on its held-out eighth, against its ancestors'
# noise floor, so the rounds stop where the noise is reached (rrf.model.ensemble.leaf_errors)
holdout_share: 0.125
