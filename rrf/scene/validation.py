"""Checks of what a user gives a scene: its sampling boxes and its fov range.

Below every other scene module (it needs only NumPy), so loading a scene, drawing training views and
reading a boxes sidecar share one check each and one error type.
"""
from __future__ import annotations

import numpy as np


class SceneError(ValueError):
    """A scene file or scene description is unusable; the message is one line."""


def validate_box(name: str, box) -> np.ndarray:
    """A (2, 3) float64 box [lo, hi]; lo == hi along an axis is allowed (a fixed coordinate)."""
    try:
        b = np.asarray(box, np.float64)
    except (TypeError, ValueError):
        raise SceneError(f"{name} must be [[x0,y0,z0],[x1,y1,z1]], got {box!r}") from None
    if b.shape != (2, 3):
        raise SceneError(f"{name} must be [[x0,y0,z0],[x1,y1,z1]], got shape {b.shape if b.ndim else 'scalar'}")
    if not np.isfinite(b).all():
        raise SceneError(f"{name} has non-finite corners")
    if (b[1] < b[0]).any():
        axes = ",".join("xyz"[i] for i in np.nonzero(b[1] < b[0])[0])
        raise SceneError(f"{name} is inverted along {axes} (hi < lo)")
    return b


def check_fov_range(fov_range, name: str = "scene.fov_range") -> tuple[float, float]:
    """(lo, hi) horizontal degrees with 0 < lo <= hi < 180, or a one-line ValueError."""
    try:
        lo, hi = (float(v) for v in fov_range)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be [lo, hi] in degrees, got {fov_range!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo <= hi < 180.0):
        raise ValueError(f"{name} must satisfy 0 < lo <= hi < 180 degrees, got [{lo:g}, {hi:g}]")
    return lo, hi
