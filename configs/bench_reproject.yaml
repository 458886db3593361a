# python -m experiments.bench_reproject [bench.ns=[2,4] bench.run_speeds=[moderate] bench.scenarios=[camera] ...]
# Reprojection against frames rendered at t + alpha (schema: experiments/bench_schemas.py BenchReprojectConfig).
defaults:
  - bench_reproject_schema
  - scene: cornell_box
  - _self_
  - preset: none
  - optional preset_section/camera@camera: ${preset}
  - optional preset_section/data@data: ${preset}
  - optional preset_section/model@model: ${preset}
  - optional preset_section/partition@partition: ${preset}
  - optional preset_section/train@train: ${preset}
  - optional preset_bench_reproject: ${preset}
  - override hydra/job_logging: stdout

camera:
  width: 256
  height: 256

# A small RRF (cached under runs/models/ by rrf.realtime.runs.obtain_model): the model's accuracy
# does not matter here, I-frames and ground truth come from the same renderer. The paper's network
# size (20, 10) so the I-frame timing is representative.
data:
  train_lights: 12
  train_cameras: 4
  val_lights: 3
  val_cameras: 2
  test_lights: 2
  test_cameras: 1
  width: 32
  height: 32
  spp: 64
model:
  hidden: [20, 10]
partition:
  split_rule: box
  max_depth: 3
  max_leaves: 8
  min_samples: 128
train:
  iterations: 300
  max_samples_per_leaf: 2048

bench:
  out_dir: runs/bench_reproject/${now:%Y-%m-%d_%H-%M-%S}

hydra:
  run:
    dir: ${bench.out_dir}
  output_subdir: .hydra
  job:
    chdir: false
