"""The Mitsuba scene layer: everything of rrf that needs Mitsuba (or describes what it renders).

validation (box and fov checks, SceneError), backend (variant choice), load (LoadedScene: ids,
poses, the point light), library (built-in scenes), leaks (rays between a room's walls), materials
(BSDF attributes), camera (pixel-centre rays, projection), gbuffer (G-buffers, direct light),
reference (path-traced direct/indirect), reference_cache (references kept on disk), path_tracing
(Mitsuba's path tracer as a measured peer), training_data (views and indirect targets), poses
(movable objects as RRF inputs), flow (motion flows), motion (animated camera/light/object states),
row_products (row-by-small-matrix products on one BLAS thread), frame_channels (frame-file channel
dictionaries of renders).
"""
