# @package _global_
# preset=debug for bench_scaling: two or three small points per sweep, a 4-leaf 8-4 model.
scaling:
  resolutions: [16, 32]
  size: 32
  partitions: [1, 4]
  lights: [1, 2]
  ns: [2, 4]
  bframe_size: 32
  bframe_repeats: 2
  hidden: [8, 4]
  leaves: 4
  leaf_counts: [4, 8]
  leaf_samples: 16
  leaf_steps: 2
  leaf_frame_size: 32
  triangle_counts: [100, 1000]
