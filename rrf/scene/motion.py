"""Animated scene states: camera, point light and one rigid object, linear in time.

A ``Motion`` maps normalised time u in [0, 1] to a camera (origin and target interpolated linearly),
a light position (linear) and the moving object's rigid pose (translation linear, rotation about the
world y axis with a linearly changing angle). ``render_state`` renders one state with the RRF;
``flows_between`` gives the forward/backward flow fields of two rendered states (rrf.scene.flow);
``poses_with`` the object poses of a state without moving the scene.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rrf.scene.camera import Camera, make_camera
from rrf.scene.flow import motion_flow
from rrf.scene.gbuffer import GBuffer
from rrf.scene.load import LoadedScene


@dataclass(frozen=True)
class Motion:
    """Start and end of a linear motion; object_id None (or no translation/angle) for a static scene."""

    cam_origin: tuple  # ((3,), (3,)) start and end
    cam_target: tuple
    light: tuple
    object_id: str | None = None
    object_translation: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    object_angle_deg: tuple = (0.0, 0.0)
    up: tuple = (0.0, 1.0, 0.0)
    fov: float = 40.0
    width: int = 128
    height: int = 128


class State(NamedTuple):
    camera: Camera
    light: np.ndarray
    poses: dict  # object id -> (4, 4)


def _lerp(a, b, u):
    return (1.0 - u) * np.asarray(a, np.float64) + u * np.asarray(b, np.float64)


def rigid(translation, angle_deg: float) -> np.ndarray:
    """4x4 transform: rotate about the y axis through the origin, then translate."""
    a = np.radians(angle_deg)
    M = np.eye(4)
    M[:3, :3] = [[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]]
    M[:3, 3] = translation
    return M


def rigid_about(centre, translation, angle_deg: float) -> np.ndarray:
    """Rotation about a vertical axis through ``centre`` (world), then a translation."""
    c = np.asarray(centre, np.float64)
    T0, T1 = np.eye(4), np.eye(4)
    T0[:3, 3], T1[:3, 3] = -c, c
    return rigid(translation, 0.0) @ T1 @ rigid((0.0, 0.0, 0.0), angle_deg) @ T0


def state_at(motion: Motion, u: float, pivot=None) -> State:
    """The scene state at normalised time u (0 = start, 1 = end)."""
    cam = make_camera(_lerp(*motion.cam_origin, u), _lerp(*motion.cam_target, u), motion.up, motion.fov, motion.width, motion.height)
    poses = {}
    if motion.object_id is not None:
        tr = _lerp(*motion.object_translation, u)
        ang = float(_lerp(motion.object_angle_deg[0], motion.object_angle_deg[1], u))
        poses[motion.object_id] = rigid_about(pivot if pivot is not None else (0.0, 0.0, 0.0), tr, ang)
    return State(cam, _lerp(*motion.light, u), poses)


def apply_state(scene: LoadedScene, state: State) -> np.ndarray:
    """Move the scene's objects and light to ``state``; returns all object poses (K, 4, 4).

    ``state.poses`` may name an object or its movable unit (an instance moves all its shapes). A unit
    already at exactly its wanted pose is left alone (an exact comparison, cheaper than ``np.allclose``
    per unit; every I-frame and every re-rendered B-frame pays it)."""
    wanted = {scene.handle_of(oid): np.asarray(M, np.float64) for oid, M in state.poses.items()}
    rest = np.eye(4)
    for handle, ks in scene._handles.items():
        M = wanted.get(handle, rest)
        if not np.array_equal(scene.poses[ks[0]], M):
            scene.set_pose(handle, M)
    scene.set_light(state.light)
    return scene.poses.copy()


def poses_with(scene: LoadedScene, transforms: dict) -> np.ndarray:
    """All object poses (K, 4, 4) as ``LoadedScene.set_pose`` would leave them with each movable unit
    named in ``transforms`` {object id: (4, 4)} moved there and every other object as it is now; the
    scene itself does not move (a flow to a state that is never rendered needs only its poses)."""
    out = scene.poses.copy()
    for oid, M in transforms.items():
        out[scene._handles[scene.handle_of(oid)]] = np.asarray(M, np.float64).reshape(4, 4)
    return out


def object_pivot(scene: LoadedScene, object_id: str | None):
    """Centre of an object's rest bounding box (the rotation axis of its motion)."""
    if object_id is None:
        return None
    bb = scene.object_bbox(object_id)
    return 0.5 * (bb[0] + bb[1])


def flows_between(g0: GBuffer, s0: State, poses0: np.ndarray, g1: GBuffer, s1: State, poses1: np.ndarray):
    """(forward flow of frame 0 to 1, backward flow of frame 1 to 0), each (H, W, 3)."""
    fwd = motion_flow(g0, s0.camera, s1.camera, poses0, poses1)
    bwd = motion_flow(g1, s1.camera, s0.camera, poses1, poses0)
    return fwd, bwd


def default_motion(scene: LoadedScene, width: int, height: int, camera_sweep: float, light_sweep: float,
                   object_sweep: float) -> Motion:
    """A sideways camera move, a light moving across its box, and the scene's movable object sliding
    and turning; all inside the scene's boxes."""
    d = scene.defaults
    o = np.asarray(d.camera_origin, np.float64)
    t = np.asarray(d.camera_target, np.float64)
    cb, lb = scene.camera_box, scene.light_box
    dx = np.array([camera_sweep / 2, 0.0, 0.0])
    o0, o1 = np.clip(o - dx, cb[0], cb[1]), np.clip(o + dx, cb[0], cb[1])
    l = np.asarray(d.light, np.float64)
    dl = np.array([light_sweep / 2, 0.0, light_sweep / 4])
    l0, l1 = np.clip(l - dl, lb[0], lb[1]), np.clip(l + dl, lb[0], lb[1])
    obj = d.movable[0] if d.movable else None
    return Motion(
        cam_origin=(tuple(o0), tuple(o1)), cam_target=(tuple(t), tuple(t + np.array([0.05, 0.0, 0.0]))),
        light=(tuple(l0), tuple(l1)), object_id=obj,
        object_translation=((0.0, 0.0, 0.0), (0.0, 0.0, object_sweep)), object_angle_deg=(0.0, 30.0 * object_sweep / 0.25),
        up=tuple(d.camera_up), fov=float(d.camera_fov), width=width, height=height,
    )
