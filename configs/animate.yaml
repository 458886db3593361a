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
# Trade measured on the default sequence (README, "The main job on this machine"; fresh clone, load ~1):
# B-frame relMSE 2.90x (fast mode) -> 1.23x that of RRF renders of the same frames, effective frame rate
# 2.02x -> 1.33x that of RRF every frame (a re-render call in nearly every B-frame). The report shows both modes from
# one run (animate.compare_fast; its silhouettes rule animate.fast_silhouettes, default mix);
# reproject.silhouettes=mix reproject.color_tol=0 shows the fast one.
reproject:
  silhouettes: reject
  color_tol: 0.3
