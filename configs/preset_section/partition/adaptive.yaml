# preset=adaptive's partition section (configs/preset/adaptive.yaml).
grow_data: true
# a leaf with too few validation samples is judged on its held-out eighth, against its ancestors'
# noise floor, so the rounds stop where the noise is reached (rrf.model.ensemble.leaf_errors)
holdout_share: 0.125
# and a leaf stops within its noise unless its excess over it is two standard errors above what
# noise_factor allows (a leaf measured on tens of samples is not fed for an excess they cannot show)
noise_z: 2.0
