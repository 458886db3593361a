# preset=adaptive's data section (configs/preset/adaptive.yaml): half the default training views to
# start from; the rounds add views where the tree needs them.
train_lights: 24
