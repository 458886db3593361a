# @package _global_
# B-frames: number of frame intervals n (2..8) x fixed-point search iterations, on the reprojection
# benchmark (ground truth rendered at t + k/n; PSNR, fail fraction and ms per B-frame; baselines beside):
#   python -m experiments.bench_reproject +sweep=bframes
#   python -m experiments.gather runs/sweeps/bframes
# 21 runs of a few minutes each on 2 CPU cores (every run renders its own I-frames and ground truth);
# bframes_small is the quick variant. Initialisations: bframes_init.
hydra:
  mode: MULTIRUN
  sweep:
    dir: runs/sweeps/bframes
    subdir: ${hydra.job.num}
  sweeper:
    params:
      bench.ns: "[2],[3],[4],[5],[6],[7],[8]"
      reproject.iterations: 1,3,5

camera:
  width: 128
  height: 128
bench:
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
