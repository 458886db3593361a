# preset=debug's data section (configs/preset/debug.yaml).
train_lights: 6
train_cameras: 2
val_lights: 2
val_cameras: 1
test_lights: 2
test_cameras: 1
width: 24
height: 24
spp: 32
