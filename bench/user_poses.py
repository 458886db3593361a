"""Poses of declared movable objects for bench_rrf's user-like split.

Each user-like configuration (light, camera, fov: ``training_data.user_views``) also places every
declared movable object (``rrf.scene.poses``) at a pose drawn uniformly inside its declared range:
translation (world units, the offset from the rest pose) and angle (degrees about the vertical axis
through the rest pivot). The draws come from a stream of their own (the bench seed and
``POSE_STREAM``), so the configurations' lights and cameras are those of a scene without movable
objects. A scene with several point lights also draws each configuration's movable lights, each
inside its own box (:func:`draw_lights`, ``LIGHT_STREAM``). The reference, the path tracer and the RRF frame of a configuration are rendered inside
:func:`posed`, which puts every object back where it was afterwards.
"""
from __future__ import annotations

from contextlib import contextmanager

import numpy as np

from rrf.scene import poses as posing

#: The user-like poses' seed stream (distinct from training_data's split and user streams).
POSE_STREAM = 0x506F5345
#: The user-like configurations' point-light positions' stream (several point lights, rrf.scene.point_lights).
LIGHT_STREAM = 0x4C494748


def draw_poses(scene, n: int, seed: int) -> list[dict]:
    """``n`` configurations' poses {object id: (translation (3,), angle degrees)} of the scene's
    declared movable objects (``[{}] * n`` for a static scene), uniform in each declared range, from
    the explicit generator of ``seed`` and ``POSE_STREAM``: the same seed draws the same poses."""
    ranges = posing.movable(scene)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), POSE_STREAM]))
    out = []
    for _ in range(int(n)):
        out.append({oid: r.sample(rng) for oid, r in ranges.items()})
    return out


def draw_lights(scene, n: int, seed: int) -> list[np.ndarray] | None:
    """``n`` configurations' positions (M, 3) of a several-point-lights scene's movable lights, each
    uniform in its own box (rrf.scene.point_lights.movable_boxes), from the explicit generator of
    ``seed`` and ``LIGHT_STREAM``; None for a scene without several point lights."""
    from rrf.scene.point_lights import movable_boxes

    if not getattr(scene, "point_lights", ()):
        return None
    boxes = list(movable_boxes(scene).values())
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), LIGHT_STREAM]))
    return [np.array([rng.uniform(b[0], b[1]) for b in boxes], np.float64).reshape(-1, 3) for _ in range(int(n))]


def pose_record(pose: dict) -> dict:
    """A configuration's poses as results.json holds them: {object id: {translation, angle}}."""
    return {oid: {"translation": np.asarray(t, np.float64).tolist(), "angle": float(a)} for oid, (t, a) in pose.items()}


@contextmanager
def posed(scene, pose: dict | None):
    """Move the declared objects to ``pose`` (checked against their ranges: one-line ValueError) for
    the block, then put each moved object back at the transform it had before."""
    if not pose:
        yield
        return
    before = {oid: scene.transform_of(oid) for oid in pose}  # an object's or a spot light's
    try:
        posing.set_poses(scene, pose)
        yield
    finally:
        for oid, M in before.items():
            scene.set_pose(oid, M)
