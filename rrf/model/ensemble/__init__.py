"""The whole RRF: a kd-tree over position with one small network per leaf.

model (the :class:`RRFModel` pytree and the per-sample reference prediction), grouped (per-leaf
tiles through batched matmuls: the renderer's prediction), blending (render-time leaf blending),
fit (the adaptive fit), fit_config (its configuration). The names below are the package's public interface.
"""
from rrf.model.ensemble.blending import (BLEND_WIDTH, BlendSlots, blend_slots, model_blend_table, predict_blended,
                                         predict_slots)
from rrf.model.ensemble.fit import STOP_REASONS, fit_rrf
from rrf.model.ensemble.fit_config import RELATIVE_CHANNEL_MIN, FitConfig
from rrf.model.ensemble.grouped import (CHUNK_SAMPLES, grouping_indices, predict_grouped, predict_lights,
                                        predict_rows, static_plan)
from rrf.model.ensemble.model import RRFModel, predict_gather

__all__ = [
    "BLEND_WIDTH", "BlendSlots", "CHUNK_SAMPLES", "FitConfig", "RELATIVE_CHANNEL_MIN", "RRFModel", "STOP_REASONS",
    "blend_slots", "fit_rrf", "grouping_indices", "model_blend_table", "predict_blended", "predict_gather",
    "predict_grouped", "predict_lights", "predict_rows", "predict_slots", "static_plan",
]
