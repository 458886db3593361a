"""Where a rendered view leaves what its RRF was trained on: the light outside the run's light box, the
camera's origin or target outside its camera or target box, an object's pose outside its declared range.

The networks still answer there (their inputs are clipped at two half-extents of each leaf's box,
docs/design.md "Normalisation"), so the renderer does not refuse such a view: the command warns on
stderr and flags the frame's JSON. A point on a box's face is inside (``TOL`` world units, or degrees
for a pose's angle, of slack). Pure numpy, no scene needed.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

TOL = 1e-6


def outside_box(points, box) -> np.ndarray:
    """(N,) True where a point (N, D) lies outside the axis-aligned box (2, D) = (min corner, max corner)."""
    p = np.atleast_2d(np.asarray(points, np.float64))
    b = np.asarray(box, np.float64).reshape(2, -1)
    return ((p < b[0] - TOL) | (p > b[1] + TOL)).any(axis=1)


def _fmt(v) -> str:
    return "[" + ",".join(f"{float(x):.6g}" for x in np.ravel(v)) + "]"


def _box(b) -> str:
    return "[" + ",".join(_fmt(c) for c in np.asarray(b, np.float64).reshape(2, -1)) + "]"


def extrapolation(boxes: Mapping, lights, origin, target, poses: Mapping | None = None,
                  pose_ranges: Mapping | None = None, fov: float | None = None,
                  fov_range=None) -> tuple[dict, list[str]]:
    """(flags, warnings) of one view against a run's training ranges.

    ``boxes``: ``light_box``, ``camera_box``, ``target_box`` (each (2, 3), world units); ``lights``
    (K, 3) light positions; ``origin``, ``target`` (3,) the camera's; ``poses`` {object id: (translation
    (3,), angle degrees)} and ``pose_ranges`` {object id: (translation box (2, 3), angle range (2,))};
    ``fov`` the camera's horizontal fov and ``fov_range`` (lo, hi) the training views' (degrees; either
    None: not checked).
    Flags: ``{"light": bool, "camera": bool, "pose": {object id: bool}}``; one warning line per
    quantity outside its box, e.g. ``light [5,5,5] is outside the trained light box [[..],[..]]: the RRF
    extrapolates``."""
    warn = []
    L = np.asarray(lights, np.float64).reshape(-1, 3)
    out_l = outside_box(L, boxes["light_box"])
    for p in L[out_l]:
        warn.append(f"light {_fmt(p)} is outside the trained light box {_box(boxes['light_box'])}: the RRF extrapolates")
    cam = False
    for name, point, key in (("camera origin", origin, "camera_box"), ("camera target", target, "target_box")):
        if outside_box(point, boxes[key])[0]:
            cam = True
            warn.append(f"{name} {_fmt(point)} is outside the trained {key.replace('_', ' ')} {_box(boxes[key])}: "
                        "the RRF extrapolates")
    if fov is not None and fov_range is not None and outside_box([[float(fov)]], np.reshape(fov_range, (2, 1)))[0]:
        cam = True
        warn.append(f"camera fov {float(fov):.6g} deg is outside the trained fov range {_fmt(fov_range)}: the RRF extrapolates")
    pose_flags = {}
    for oid, (tr, ang) in (poses or {}).items():
        if oid not in (pose_ranges or {}):
            continue
        t_box, a_rng = pose_ranges[oid]
        box = np.concatenate([np.asarray(t_box, np.float64).reshape(2, 3), np.asarray(a_rng, np.float64).reshape(2, 1)], axis=1)
        pose_flags[oid] = bool(outside_box(np.append(np.asarray(tr, np.float64).reshape(3), float(ang)), box)[0])
        if pose_flags[oid]:
            warn.append(f"pose of {oid} (translation {_fmt(tr)}, angle {float(ang):.6g} deg) is outside its trained range "
                        f"(translation {_box(t_box)}, angle {_fmt(a_rng)}): the RRF extrapolates")
    return {"light": bool(out_l.any()), "camera": cam, "pose": pose_flags}, warn


def scene_boxes(scene) -> dict:
    """The training boxes of a loaded scene (``light_box``, ``camera_box``, ``target_box``; a run's scene
    reloads with the boxes it was trained on) as (2, 3) arrays."""
    return {k: np.asarray(getattr(scene, k), np.float64) for k in ("light_box", "camera_box", "target_box")}


def trained_fov_range(scene, meta: Mapping) -> tuple[float, float] | None:
    """The horizontal fov range (degrees) a run's training views were drawn from: the declared or default
    range of independent views (rrf.scene.training_data.fov_range_of), the scene's one fov for a grid of
    views; None when the run's record does not say its layout."""
    from rrf.scene.training_data import fov_range_of

    layout = ((meta.get("coverage") or {}).get("train") or {}).get("layout")
    if layout == "independent":
        return fov_range_of(scene, (meta.get("scene_config") or {}).get("fov_range"))
    if layout == "grid":
        f = float(scene.defaults.camera_fov)
        return (f, f)
    return None
