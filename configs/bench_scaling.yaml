# python -m experiments.bench_scaling [preset=debug] [scene=..] [scaling.resolutions=[64,128] ...]
# Schema: experiments/config.py plus the scaling section of experiments/bench_scaling.py.
# render.repeats timed runs per point after a warm-up (the debug preset: 2).
defaults:
  - scaling_schema
  - reproject: default
  - scene: cornell_box
  - _self_
  - optional preset: none
  - override hydra/job_logging: stdout

render:
  repeats: 5

hydra:
  run:
    dir: runs/bench_scaling/${now:%Y%m%d-%H%M%S}
  output_subdir: .hydra
  job:
    chdir: false
