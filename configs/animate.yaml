defaults:
  - animate_schema
  - scene: cornell_box
  - preset: none
  - optional preset_section/camera@camera: ${preset}
  - optional preset_section/data@data: ${preset}
  - optional preset_section/model@model: ${preset}
  - optional preset_section/partition@partition: ${preset}
  - optional preset_section/train@train: ${preset}
  - optional preset_section/render@render: ${preset}
  - optional preset_section/animate@animate: ${preset}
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

# The main job moves the scene's movable objects: a built-in scene's own is declared here (its built-in
# range, SceneDefaults.movable_ranges), a scene of your own declares its in scene.movable; the RRF is
# trained with their poses as inputs. Sweeps are in the scene's own units (experiments.schema_sections).
scene:
  movable_builtin: true

# B-frames whose reprojection is unreliable go to the RRF re-render (reproject.blend): pixels shown from one
# direction on an edge that crossed the pixel centre between the I-frames, and blended pixels whose two
# colours disagree by more than color_tol (a moving light's shadows, the moving object's wrong matches).
# This trades frame rate for a lower B-frame error; the report shows both modes from one run
# (animate.compare_fast; reproject.silhouettes=mix reproject.color_tol=0 is the fast one). Colours are read at
# the nearest texel: with the edges handed to the renderer, bilinear lookups would only blur the I-frames'
# texels. Figures of both trades: docs/results/main-job.md.
reproject:
  silhouettes: reject
  color_tol: 0.3
  color_filter: nearest
