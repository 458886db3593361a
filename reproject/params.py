"""Parameters of the bidirectional reprojection, as a JAX pytree.

``eps1`` and ``eps2`` are pytree leaves (traced: changing them does not recompile); the other
fields are static metadata (part of the tree structure: changing them recompiles).
"""
from __future__ import annotations

import dataclasses
import math
from functools import partial

import jax

FALLBACKS = ("residual", "callback")
COLOR_FILTERS = ("bilinear", "nearest")


@partial(
    jax.tree_util.register_dataclass,
    data_fields=["eps1", "eps2"],
    meta_fields=["iterations", "plain", "dual", "latest", "color_filter"],
)
@dataclasses.dataclass(frozen=True)
class SearchParams:
    """Search and visibility settings.

    eps1: screen residual tolerance in pixels; a search converged where e < eps1 and its final
        position is on the screen. Default 0.5 px (measurements: reproject/README.md).
    eps2: relative depth tolerance; two converged searches see the same surface where
        |z^f - z^b| < eps2 * max(|z^f|, |z^b|) (or z^f == z^b, which covers both at +inf).
    iterations: fixed-point iterations m per seed (default 3).
    plain / dual / latest: which search initialisations run; per pixel the nearest converged seed
        wins, else the lowest residual (search.best_of_seeds).
    color_filter: "bilinear" (default) or "nearest" colour lookups.
    """

    eps1: float = 0.5
    eps2: float = 0.05
    iterations: int = 3
    plain: bool = True
    dual: bool = True
    latest: bool = True
    color_filter: str = "bilinear"

    def __post_init__(self):
        # Static fields are always plain Python values; eps may be tracers inside jit.
        if not isinstance(self.iterations, int) or isinstance(self.iterations, bool) or self.iterations < 0:
            raise ValueError(f"iterations must be an integer >= 0, got {self.iterations!r}")
        for name in ("plain", "dual", "latest"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"init flag {name} must be true or false, got {getattr(self, name)!r}")
        if not (self.plain or self.dual or self.latest):
            raise ValueError("at least one search initialisation (plain, dual, latest) must be enabled")
        if self.color_filter not in COLOR_FILTERS:
            raise ValueError(f"color_filter must be one of {COLOR_FILTERS}, got {self.color_filter!r}")
        if isinstance(self.eps1, (int, float)) and not (math.isfinite(self.eps1) and self.eps1 > 0):
            raise ValueError(f"eps1 must be a finite number > 0 (pixels), got {self.eps1!r}")
        if isinstance(self.eps2, (int, float)) and not (math.isfinite(self.eps2) and self.eps2 >= 0):
            raise ValueError(f"eps2 must be a finite number >= 0 (relative depth), got {self.eps2!r}")
