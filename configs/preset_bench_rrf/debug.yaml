# @package _global_
# preset=debug for bench_rrf: one scene, the debug budget only, short rate/ladder/race runs.
spp: 16
bench:
  scenes: [cornell_box]
  budgets: [debug]
  test_image_size: 16
  matmul_size: 256
  rate_repeats: 3
  gather_repeats: 1
  spp_ladder: [1, 2, 4]
  pt_repeats: 1
  pt_min_spp: 1
  optim:
    max_samples_per_leaf: 256
    hidden: [8, 4]
    adam_steps: 50
    adam_chunk: 25
    lm_iterations: 2
  user_split:
    configs: 4
    width: 16
    height: 16
    pt_spp: 8
    reference_spp: 64
    worst_shown: 2
