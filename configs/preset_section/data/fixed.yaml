# preset=fixed's data section (configs/preset/fixed.yaml): half the default training views.
train_lights: 24
