"""Parameters of the bidirectional reprojection, as a JAX pytree.

The fields, defaults and their meaning are defined once, in ``reproject.checks.SearchFields`` (no
JAX); ``SearchParams`` registers them as a pytree: ``eps1``, ``eps2`` and ``color_tol`` are leaves (traced: changing
them does not recompile); the other fields are static metadata (part of the tree structure: changing
them recompiles).
"""
from __future__ import annotations

import dataclasses
from functools import partial

import jax

from .checks import COLOR_FILTERS, EXTRA_SEEDS, FILLS, SILHOUETTES, SearchFields  # noqa: F401  (re-exported)


@partial(
    jax.tree_util.register_dataclass,
    data_fields=["eps1", "eps2", "color_tol"],
    meta_fields=["iterations", "plain", "dual", "latest", "color_filter", "fill", "extra_seeds",
                 "nearest_iterations", "silhouettes"],
)
@dataclasses.dataclass(frozen=True)
class SearchParams(SearchFields):
    """Search and visibility settings: see reproject.checks.SearchFields."""
