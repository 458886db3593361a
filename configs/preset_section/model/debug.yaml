# preset=debug's model section (configs/preset/debug.yaml).
hidden: [8, 4]
