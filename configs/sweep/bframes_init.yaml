# @package _global_
# B-frames: search initialisations (plain / dual / latest seeds, on and off) x iterations at n = 4:
#   python -m experiments.bench_reproject +sweep=bframes_init
# (init_plain stays on, so no point has every seed off.)
hydra:
  mode: MULTIRUN
  sweep:
    dir: runs/sweeps/bframes_init
    subdir: ${hydra.job.num}
  sweeper:
    params:
      reproject.init_dual: true,false
      reproject.init_latest: true,false
      reproject.iterations: 1,2,3,5

camera:
  width: 128
  height: 128
bench:
  ns: [4]
  scenarios: [both]
  run_speeds: [moderate]
  methods: [bidirectional]
  ablation: false
  glossy: false
  timing: false
  aa_supersample: 0
  plots: false
  flip: false
  repeats: 3
