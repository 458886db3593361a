# python -m experiments.bench_scene_load [preset=debug] [scene_load.counts=[100,1000] ...]
# Schema: experiments/bench_schemas.py BenchSceneLoadConfig; preset_bench_scene_load/<preset> shrinks scene_load.*.
defaults:
  - bench_scene_load_schema
  - _self_
  - preset: none
  - optional preset_bench_scene_load: ${preset}
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: runs/bench_scene_load/${now:%Y%m%d-%H%M%S}
  output_subdir: .hydra
  job:
    chdir: false
