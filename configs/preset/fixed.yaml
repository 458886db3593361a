# @package _global_
# preset=fixed: one tree budget for every scene, the one the figures of docs/results marked "fixed" were
# made with: the default views halved (24 lights x 6 cameras), leaves split at their box's middle, at
# most 64 leaves and depth 6, 256 training samples a leaf to split. The default instead lets the error
# and the noise end the tree (docs/results/training.md). Its values live in
# preset_section/<section>/fixed.yaml, composed like preset=debug's.
