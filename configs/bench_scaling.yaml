# python -m experiments.bench_scaling [preset=debug] [scene=..] [scaling.resolutions=[64,128] ...]
# Schema: experiments/bench_schemas.py BenchScalingConfig; preset_bench_scaling/<preset> shrinks scaling.* with the preset.
# render.repeats timed runs per point after a warm-up (the debug preset: 2).
defaults:
  - bench_scaling_schema
  - scene: cornell_box
  - _self_
  - preset: none
  - optional preset_section/render@render: ${preset}
  - optional preset_bench_scaling: ${preset}
  - override hydra/job_logging: stdout

render:
  repeats: 5

hydra:
  run:
    dir: runs/bench_scaling/${now:%Y%m%d-%H%M%S}
  output_subdir: .hydra
  job:
    chdir: false
