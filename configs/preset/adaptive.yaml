# @package _global_
# preset=adaptive: preset=deep's tree (leaves split at their samples' middle, the leaf and depth caps
# derived from the data and the machine, a split only where both children keep 1,024 training
# samples) on the default training views, with views added where a split would starve a child
# (partition.grow_data; docs/results/training.md, "Training data sized to the tree"), and an eighth
# of the training samples held out to judge the leaves with too few validation samples against
# their noise (partition.holdout_share), so no leaf within its noise is fed. Its values live
# in preset_section/partition/adaptive.yaml, composed like preset=debug's.
