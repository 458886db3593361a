"""The Mitsuba scene layer: everything of rrf that needs Mitsuba (or describes what it renders).

validation (box and fov checks, SceneError), backend (variant choice), load (LoadedScene: ids, poses, the point light), library (built-in
scenes), materials (BSDF attributes), camera (pixel-centre rays, projection), gbuffer (G-buffers,
direct light), reference (path-traced direct/indirect), training_data (views and indirect targets),
flow (motion flows), motion (animated camera/light/object states), frame_channels (frame-file
channel dictionaries of renders).
"""
