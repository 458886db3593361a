# @package _global_
# A quick B-frame sweep (64 x 64, n in one run): search iterations, with the baselines in every run:
#   python -m experiments.bench_reproject +sweep=bframes_small
#   python -m experiments.gather runs/sweeps/bframes_small
hydra:
  mode: MULTIRUN
  sweep:
    dir: runs/sweeps/bframes_small
    subdir: ${hydra.job.num}
  sweeper:
    params:
      reproject.iterations: 1,2,3,5

camera:
  width: 64
  height: 64
bench:
  ns: [2, 4, 8]
  scenarios: [both]
  run_speeds: [moderate]
  methods: [bidirectional, reverse, splat, crossfade]
  ablation: false
  glossy: false
  timing: false
  aa_supersample: 0
  plots: false
  flip: false
  repeats: 3
