# python -m experiments.bench_rrf [preset=debug] [bench.scenes=[cornell_box]] [bench.*=..]
# Schema: experiments/config.py plus the bench section of experiments/bench_rrf.py.
# _self_ comes before the preset so preset=debug also shrinks the sizes set here.
defaults:
  - bench_rrf_schema
  - reproject: default
  - scene: cornell_box
  - _self_
  - optional preset: none
  - override hydra/job_logging: stdout

camera:            # RRF frame, rates, stage timing and equal-quality comparison (the paper's size)
  width: 512
  height: 512
spp: 4096          # equal-quality reference (independent seed) on every bench.eq_stride-th pixel
render:
  repeats: 7       # timed renders after a warm-up (stage table)

hydra:
  run:
    dir: runs/bench_rrf/${now:%Y%m%d-%H%M%S}
  output_subdir: .hydra
  job:
    chdir: false
