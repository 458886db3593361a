"""Validation of search parameters without importing JAX (the command line checks them before JAX loads)."""
from __future__ import annotations

import math

COLOR_FILTERS = ("bilinear", "nearest")
FILLS = ("residual", "farther")  # colour of a failed pixel (blend.shade)


def check_search_params(eps1=0.5, eps2=0.05, iterations=3, plain=True, dual=True, latest=True, color_filter="bilinear",
                        fill="residual") -> None:
    """ValueError (one line) for values SearchParams does not accept; traced eps values are not checked."""
    if not isinstance(iterations, int) or isinstance(iterations, bool) or iterations < 0:
        raise ValueError(f"iterations must be an integer >= 0, got {iterations!r}")
    for name, v in (("plain", plain), ("dual", dual), ("latest", latest)):
        if not isinstance(v, bool):
            raise ValueError(f"init flag {name} must be true or false, got {v!r}")
    if not (plain or dual or latest):
        raise ValueError("at least one search initialisation (plain, dual, latest) must be enabled")
    if color_filter not in COLOR_FILTERS:
        raise ValueError(f"color_filter must be one of {COLOR_FILTERS}, got {color_filter!r}")
    if fill not in FILLS:
        raise ValueError(f"fill must be one of {FILLS}, got {fill!r}")
    if isinstance(eps1, (int, float)) and not (math.isfinite(eps1) and eps1 > 0):
        raise ValueError(f"eps1 must be a finite number > 0 (pixels), got {eps1!r}")
    if isinstance(eps2, (int, float)) and not (math.isfinite(eps2) and eps2 >= 0):
        raise ValueError(f"eps2 must be a finite number >= 0 (relative depth), got {eps2!r}")
