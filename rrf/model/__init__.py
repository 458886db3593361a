"""The RRF model and its fitting, pure JAX: never imports Mitsuba or rrf.scene.

features (input attributes), normalize (per-leaf affine maps), partition (kd-tree over position),
mlp (the one-network MLP, a Flax module), train (one-network steps vmapped over leaves: Adam, Levenberg-Marquardt),
sharding (leaf axis over devices), ensemble (the whole model: its pytree, grouped prediction, leaf blending,
the adaptive fit), checkpoint (model files).
"""
