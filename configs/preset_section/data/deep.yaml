# preset=deep's data section (configs/preset/deep.yaml): twice the default training views.
train_lights: 48
