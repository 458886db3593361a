# One scene's data and fit spread over the jobs of an array (docs/cluster.md). Every stage and job
# reads and writes cluster.run_dir; a multirun's Hydra records go under it too.
defaults:
  - train_rrf_cluster_schema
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
    dir: ${cluster.run_dir}
  sweep:
    dir: ${cluster.run_dir}/jobs/${cluster.stage}
    subdir: ${hydra.job.num}
  output_subdir: .hydra
  job:
    chdir: false
