"""Parameters of the bidirectional reprojection, as a JAX pytree.

The fields, defaults, their meaning and their validation are defined once, in
``reproject.checks.SearchFields`` (no JAX); ``SearchParams`` registers them as a pytree: the
``TRACED`` fields are leaves (changing them does not recompile); the other fields are static metadata
(part of the tree structure: changing them recompiles).
"""
from __future__ import annotations

import dataclasses
from functools import partial

import jax

from .checks import COLOR_FILTERS, EXTRA_SEEDS, FILLS, SILHOUETTES, SearchFields  # noqa: F401  (re-exported)

TRACED = ("eps1", "eps2", "color_tol")


@partial(
    jax.tree_util.register_dataclass,
    data_fields=list(TRACED),
    meta_fields=[f.name for f in dataclasses.fields(SearchFields) if f.name not in TRACED],
)
@dataclasses.dataclass(frozen=True)
class SearchParams(SearchFields):
    """Search and visibility settings: see reproject.checks.SearchFields."""
