# preset=debug's train section (configs/preset/debug.yaml).
iterations: 20
max_samples_per_leaf: 512
