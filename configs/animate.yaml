defaults:
  - animate_schema
  - scene: cornell_box
  - preset: none
  - override hydra/job_logging: stdout
  - _self_

camera:
  width: 192
  height: 192

hydra:
  run:
    dir: ${animate.out_dir}
  output_subdir: .hydra
  job:
    chdir: false

# The main job moves the scene's movable object: declare it (its built-in range, rrf.scene.library
# SceneDefaults.movable_ranges) so the RRF is trained with its pose as an input.
scene:
  movable_builtin: true
