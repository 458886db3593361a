defaults:
  - reference_schema
  - scene: cornell_box
  - preset: none
  - optional preset_section/camera@camera: ${preset}
  - optional preset_reference: ${preset}
  - override hydra/job_logging: stdout
  - _self_

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
