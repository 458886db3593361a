defaults:
  - render_rrf_schema
  - preset: none
  - optional preset_section/camera@camera: ${preset}
  - optional preset_section/render@render: ${preset}
  - override hydra/job_logging: stdout
  - _self_

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
