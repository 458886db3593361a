"""The scene's length unit: what every default length of a motion is measured in.

A built-in room is modelled in ``[-1, 1]^3`` and its defaults (boxes, sweeps, movable ranges) were
set in those units, so its unit is exactly 1 (its motions stay bit-identical). A user's scene (XML)
may be modelled in any unit: its length unit is half the largest side of its bounding box, to 6 significant digits (all
shapes, measured by ``rrf.scene.load.load_scene`` with every object at rest and kept on the scene, so
that moving an object later does not change it), so the same room in metres, centimetres or millimetres gets units in the ratio
1 : 100 : 1000 and a default motion covers the same share of it. Declared lengths (boxes, movable
ranges) are in world units and need no unit.
"""
from __future__ import annotations

import numpy as np

BUILTIN_PREFIX = "builtin:"  # the fingerprint of a built-in scene (rrf.scene.load) starts with it


def is_builtin(scene) -> bool:
    return str(getattr(scene, "fingerprint", "")).startswith(BUILTIN_PREFIX)


def length_unit(scene) -> float:
    """World units per scene unit: 1.0 for a built-in room, else half the largest side of the scene's
    bounding box (ValueError for an empty or infinite one)."""
    if is_builtin(scene):
        return 1.0
    cached = getattr(scene, "_length_unit", None)
    if cached is not None:
        return cached
    bb = np.asarray(scene.bbox, np.float64)
    half = 0.5 * float(np.max(bb[1] - bb[0]))
    if not (np.isfinite(half) and half > 0.0):
        raise ValueError(f"scene {scene.name}: its bounding box {bb.tolist()} gives no length unit")
    half = float(f"{half:.6g}")  # Mitsuba's box is float32: 6 digits make 1.01 m and 1010 mm exactly 1:1000
    scene._length_unit = half
    return half
