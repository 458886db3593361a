"""Parameters of the bidirectional reprojection, as a JAX pytree.

``eps1`` and ``eps2`` are pytree leaves (traced: changing them does not recompile); the other
fields are static metadata (part of the tree structure: changing them recompiles).
"""
from __future__ import annotations

import dataclasses
from functools import partial

import jax

from .checks import COLOR_FILTERS, FILLS, check_search_params  # noqa: F401  (re-exported)


@partial(
    jax.tree_util.register_dataclass,
    data_fields=["eps1", "eps2"],
    meta_fields=["iterations", "plain", "dual", "latest", "color_filter", "fill"],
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
    fill: colour of a failed pixel (no search converged) in the compiled frame: "residual" (default)
        the lower-residual direction's own lookup; "farther" the direction whose search ended on the
        farther surface (larger extrapolated depth; ties by residual). A failed pixel is mostly a
        disocclusion whose surface is hidden in one I-frame and hidden or off screen in the other, i.e.
        a background surface; "residual" often paints it with the occluder's colour.
    """

    eps1: float = 0.5
    eps2: float = 0.05
    iterations: int = 3
    plain: bool = True
    dual: bool = True
    latest: bool = True
    color_filter: str = "bilinear"
    fill: str = "residual"

    def __post_init__(self):
        # Static fields are always plain Python values; eps may be tracers inside jit (then unchecked).
        check_search_params(self.eps1, self.eps2, self.iterations, self.plain, self.dual, self.latest, self.color_filter,
                            self.fill)
