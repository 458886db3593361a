# @package _global_
# preset=debug for bench_stages: two scenes at the debug budget, so a test runs in seconds.
bench:
  scenes: [cornell_box, plant]
  budgets:
    cornell_box: debug
    plant: debug
