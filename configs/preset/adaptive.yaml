# @package _global_
# preset=adaptive: the default tree on half the default training views, with views added where a split
# would starve a child (partition.grow_data; docs/results/training.md, "Training data sized to the
# tree"), and an eighth of the training samples held out to judge the leaves with too few validation
# samples against their noise (partition.holdout_share), so no leaf within its noise is fed. Its values
# live in preset_section/<section>/adaptive.yaml, composed like preset=debug's.
