"""The frames before and after a rendered frame, for its flow channels (docs/design.md "Frame file"):
``fwd.*`` to a next view, ``bwd.*`` to a previous one, so that frames rendered one at a time chain
into B-frames (``render_rrf ... next_camera.origin=..`` then ``interpolate``).

A neighbour is given by config values: a camera section (origin, target, up, fov; each unset part is
this frame's, and the frame size is always this frame's), a light (unset: this frame's lights) and
poses of declared movable objects (an unlisted object keeps this frame's pose). Its flow is the main
job's (``rrf.scene.flow.motion_flow``, as ``rrf.scene.motion.flows_between`` calls it): each pixel's
surface point carried by its object's motion and projected with the neighbour's camera. A light's move
carries no surface point, so a neighbour that differs only in its light has zero displacement.
"""
from __future__ import annotations

from typing import Mapping, NamedTuple, Sequence

import numpy as np

from rrf.scene import poses as posing
from rrf.scene.camera import Camera, make_camera
from rrf.scene.flow import motion_flow
from rrf.scene.gbuffer import GBuffer
from rrf.scene.motion import poses_with

CAMERA_KEYS = ("origin", "target", "up", "fov")
REST = (np.zeros(3), 0.0)


class Neighbour(NamedTuple):
    """The state of a next or previous frame: its camera, lights (K, 3) and every declared object's pose
    {object id: (translation (3,), angle degrees)}."""

    camera: Camera
    lights: np.ndarray
    poses: dict


def _get(section, key):
    return None if section is None else section.get(key)


def neighbour_from_config(name: str, camera_section, light, pose_list: Sequence | None, scene, cam: Camera,
                          lights: np.ndarray, poses: Mapping) -> Neighbour | None:
    """The neighbour ``name`` (``next`` or ``prev``) of the frame seen by ``cam`` with ``lights`` and
    ``poses`` {object id: (translation, angle)}, from its ``<name>_camera`` section, ``<name>_light`` and
    ``<name>_pose`` list; None when none of them is set. One-line ValueError naming the key for a
    degenerate camera, a bad light, or a pose of an undeclared object or outside its declared range."""
    pose_list = list(pose_list or [])
    if all(_get(camera_section, k) is None for k in CAMERA_KEYS) and light is None and not pose_list:
        return None
    given = {k: _get(camera_section, k) for k in CAMERA_KEYS}
    vals = {k: given[k] if given[k] is not None else getattr(cam, k) for k in CAMERA_KEYS}
    try:
        camera = make_camera(vals["origin"], vals["target"], vals["up"], vals["fov"], cam.width, cam.height)
    except ValueError as exc:
        raise ValueError(f"{name}_camera: {exc}") from None
    if light is None:
        L = np.asarray(lights, np.float64).reshape(-1, 3)
    else:
        L = np.asarray(light, np.float64).reshape(-1)
        if L.shape != (3,) or not np.isfinite(L).all():
            raise ValueError(f"{name}_light must be [x,y,z] with finite values, got {list(light)}")
        L = L[None]
    declared = posing.movable(scene)
    out = {oid: poses.get(oid, REST) for oid in declared}
    for p in pose_list:
        oid, t, a = str(p["object"]), [float(v) for v in p["translation"]], float(p["angle"])
        if oid not in declared:
            raise ValueError(f"{name}_pose for {oid!r}: not a declared movable object (declared: {', '.join(declared) or 'none'})")
        try:
            declared[oid].check(t, a)
        except ValueError as exc:
            raise ValueError(f"{name}_pose: {exc}") from None
        out[oid] = (np.asarray(t, np.float64), a)
    return Neighbour(camera, L, out)


def flow_to(scene, g: GBuffer, cam: Camera, neighbour: Neighbour) -> np.ndarray:
    """(H, W, 3) flow of the frame of ``g`` (camera ``cam``, the scene's current poses) to ``neighbour``:
    screen displacement in pixels and change of view depth (``rrf.scene.flow``). The scene does not move."""
    declared = posing.movable(scene)
    to = poses_with(scene, {oid: declared[oid].transform(t, a) for oid, (t, a) in neighbour.poses.items()})
    return motion_flow(g, cam, neighbour.camera, scene.poses.copy(), to)


def describe(neighbour: Neighbour) -> dict:
    """The neighbour as plain values, for a frame's JSON record."""
    c = neighbour.camera
    return {"camera": {"origin": c.origin.tolist(), "target": c.target.tolist(), "up": c.up.tolist(), "fov": float(c.fov)},
            "lights": neighbour.lights.tolist(),
            "poses": {k: {"translation": np.asarray(t, np.float64).tolist(), "angle": float(a)}
                      for k, (t, a) in neighbour.poses.items()}}
