"""Where I-frames with flow channels come from: the hint that the errors finding one missing give
(``reproject.run`` for frame files, ``reproject.interpolate`` for buffers). No JAX here: the file
checks run before JAX is imported."""

#: Where I-frames with flows come from, for the errors that find a flow missing.
FLOW_SOURCES = {
    "fwd": "render the earlier frame with python -m experiments.render_rrf ... next_camera.origin=.. (next_camera.*, "
           "next_light, next_pose: the later frame's view), or take an I-frame of animate's frames/ (not the last)",
    "bwd": "render the later frame with python -m experiments.render_rrf ... prev_camera.origin=.. (prev_camera.*, "
           "prev_light, prev_pose: the earlier frame's view), or take an I-frame of animate's frames/ (not the first)",
}
