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
# Colours are read at the nearest texel, not bilinearly (the library's default): with the rules handing the
# edges to the renderer, bilinear lookups only blur the I-frames' texels (2026-12-22, README "Nearest colour
# lookups in the main job"; B relMSE / RRF renders', bilinear -> nearest: cornell_box 1.23x -> 1.14x,
# textured_room 2.13x -> 1.47x, the held-out glossy_room 1.05x -> 1.00x).
reproject:
  silhouettes: reject
  color_tol: 0.3
  color_filter: nearest
