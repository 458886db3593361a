# @package _global_
# preset=deep: a kd-tree as deep as the error and the noise ask, with training data sized to it
# (docs/results/training.md, "Where a leaf splits"): twice the default training views, leaves split
# at their samples' middle, the leaf and depth caps derived from the data and the machine, and a
# split only where both children keep 1,024 training samples (the default network has 723
# parameters). Its values live in preset_section/<section>/deep.yaml, composed like preset=debug's.
