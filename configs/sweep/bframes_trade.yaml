# @package _global_
# The B-frame trade: search settings (nearest iterations x latest seed first) at n = 2, 4, 8, each run
# timing its B-frame, the RRF I-frame and a path-traced frame at 512x512 in the same run; gather draws
# time per displayed frame against error (figures/bframe_trade.png, .md):
#   python -m experiments.gather sweep=bframes_trade
# 4 runs of a few minutes each on 2 CPU cores.
hydra:
  mode: MULTIRUN
  sweep:
    dir: runs/sweeps/bframes_trade
    subdir: ${hydra.job.num}
  sweeper:
    params:
      reproject.nearest_iterations: 0,2
      reproject.latest_first: false,true

bench:
  ns: [2, 4, 8]
  scenarios: [both]
  run_speeds: [moderate]
  methods: [bidirectional]
  ablation: false
  glossy: false
  aa_supersample: 0
  plots: false
  flip: false
  ffmpeg: false
  repeats: 3
  timing_reference_spp: 64
