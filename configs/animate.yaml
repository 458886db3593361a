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

# B-frames whose reprojection is unreliable go to the RRF re-render (reproject.blend): pixels shown from one
# direction on an edge that crossed the pixel centre between the I-frames, and blended pixels whose two
# colours disagree by more than color_tol (a moving light's shadows, the moving box's wrong matches).
# Trade measured on the default sequence (README, "The main job on this machine"): B-frame relMSE 3.1x ->
# 1.2x that of RRF renders of the same frames, for a re-render call in nearly every B-frame.
reproject:
  reject_silhouettes: true
  color_tol: 0.3
