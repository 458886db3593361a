"""On top of rrf.scene and rrf.model: training a scene's RRF (training), trained runs and the model
cache (runs), the real-time renderer (renderer: G-buffer, direct light, traversal, RRF), and the
builders of scenes, cameras, lights and models from a command's config sections (from_config)."""
