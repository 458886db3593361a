defaults:
  - train_rrf_schema
  - scene: cornell_box
  - preset: none
  - optional preset_section/data@data: ${preset}
  - optional preset_section/model@model: ${preset}
  - optional preset_section/partition@partition: ${preset}
  - optional preset_section/train@train: ${preset}
  - override hydra/job_logging: stdout
  - _self_

hydra:
  run:
    dir: runs/train_rrf/${scene.name}
  sweep:
    dir: runs/sweeps/${now:%Y%m%d-%H%M%S}
    subdir: ${hydra.job.num}
  output_subdir: .hydra
  job:
    chdir: false
