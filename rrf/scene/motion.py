"""Animated scene states: camera, point light and rigid objects, linear in time.

A ``Motion`` maps normalised time u in [0, 1] to a camera (origin and target interpolated linearly),
a light position (linear) and each moving object's rigid pose (translation linear, rotation about the
world y axis through its pivot with a linearly changing angle). Default lengths are in scene units
(rrf.scene.extent.length_unit: 1 for a built-in room). ``render_state`` renders one state with the RRF;
``flows_between`` gives the forward/backward flow fields of two rendered states (rrf.scene.flow);
``poses_with`` the object poses of a state without moving the scene.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rrf.scene.camera import Camera, make_camera
from rrf.scene.extent import length_unit
from rrf.scene.flow import OFFSCREEN, motion_flow
from rrf.scene.gbuffer import GBuffer
from rrf.scene.load import LoadedScene


@dataclass(frozen=True)
class Motion:
    """Start and end of a linear motion; object_id None (or no translation/angle) for a static scene.
    ``others``: further moving objects, each ``(object id, (t0, t1), (a0, a1), pivot (3,))``;
    ``spots``: declared spot lights moving the same way (rrf.scene.spot_lights; no pixels of their own)."""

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
    others: tuple = ()
    spots: tuple = ()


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
    for oid, trs, angs, piv in (*motion.others, *motion.spots):
        poses[oid] = rigid_about(piv, _lerp(*trs, u), float(_lerp(angs[0], angs[1], u)))
    return State(cam, _lerp(*motion.light, u), poses)


def apply_state(scene: LoadedScene, state: State) -> np.ndarray:
    """Move the scene's objects and light to ``state``; returns all object poses (K, 4, 4).

    ``state.poses`` may name an object or its movable unit (an instance moves all its shapes). A unit
    already at exactly its wanted pose is left alone (an exact comparison, cheaper than ``np.allclose``
    per unit; every I-frame and every re-rendered B-frame pays it)."""
    wanted = {scene.handle_of(oid): np.asarray(M, np.float64) for oid, M in state.poses.items() if not scene.is_spot(oid)}
    for oid, M in state.poses.items():  # a declared spot light: its own transform (rrf.scene.spot_lights)
        if scene.is_spot(oid) and not np.array_equal(scene.transform_of(oid), M):
            scene.set_pose(oid, M)
    rest = np.eye(4)
    for handle, ks in scene._handles.items():
        M = wanted.get(handle, rest)
        if not np.array_equal(scene.poses[ks[0]], M):
            scene.set_pose(handle, M)
    if not scene.point_lights:  # several point lights: a frame lights each (rrf.scene.point_lights.frame_lights)
        scene.set_light(state.light)
    return scene.poses.copy()


def poses_with(scene: LoadedScene, transforms: dict) -> np.ndarray:
    """All object poses (K, 4, 4) as ``LoadedScene.set_pose`` would leave them with each movable unit
    named in ``transforms`` {object id: (4, 4)} moved there and every other object as it is now; the
    scene itself does not move (a flow to a state that is never rendered needs only its poses). A
    spot light named there is left out: it has no pixels to flow."""
    out = scene.poses.copy()
    for oid, M in transforms.items():
        if scene.is_spot(oid):
            continue
        out[scene._handles[scene.handle_of(oid)]] = np.asarray(M, np.float64).reshape(4, 4)
    return out


def object_pivot(scene: LoadedScene, object_id: str | None):
    """Centre of an object's rest bounding box (the rotation axis of its motion): a declared object's
    recorded one (rrf.scene.poses.MovableRange.pivot, whatever its pose now), else its current box's."""
    if object_id is None:
        return None
    declared = (getattr(scene, "movable", None) or {}).get(object_id)
    if declared is not None:
        return np.asarray(declared.pivot, np.float64)
    bb = scene.object_bbox(object_id)
    return 0.5 * (bb[0] + bb[1])


def flows_between(g0: GBuffer, s0: State, poses0: np.ndarray, g1: GBuffer, s1: State, poses1: np.ndarray):
    """(forward flow of frame 0 to 1, backward flow of frame 1 to 0), each (H, W, 3)."""
    fwd = motion_flow(g0, s0.camera, s1.camera, poses0, poses1)
    bwd = motion_flow(g1, s1.camera, s0.camera, poses1, poses0)
    return fwd, bwd


def moving_objects(motion: Motion) -> list[str]:
    """Ids of the objects whose pose changes over the motion."""
    moves = lambda a, b: not np.array_equal(np.asarray(a, np.float64), np.asarray(b, np.float64))  # noqa: E731
    out = [motion.object_id] if motion.object_id is not None and (
        moves(*motion.object_translation) or moves(*motion.object_angle_deg)) else []
    return out + [oid for oid, trs, angs, _ in motion.others if moves(*trs) or moves(*angs)]


def _mean_px(flow: np.ndarray, mask: np.ndarray) -> tuple[float, int]:
    """(mean screen displacement in pixels, pixel count) of the flow's pixels in ``mask`` that stay
    in front of the other camera."""
    px = np.linalg.norm(flow[..., :2], axis=-1)[mask]
    px = px[px < 0.5 * OFFSCREEN]
    return (float(px.mean()) if px.size else 0.0), int(px.size)


def pixel_motion(scene: LoadedScene, motion: Motion) -> dict:
    """How far the motion moves things on screen over the whole sequence (u = 0 to 1), measured from
    motion flows (rrf.scene.flow) of the first and last frames, forward and backward pooled:
    ``camera_px``, mean pixel displacement of the static surfaces with the objects held (the camera's
    own motion); per moving object ``objects[id] = {"px", "pixels"}``, mean displacement of its pixels
    with the camera held and their count; ``light_world`` and ``light_scene_units``, the light's
    displacement (a light has no pixels; with several point lights the largest, and ``lights[id]``
    each movable one's). Leaves the scene at the motion's start."""
    from rrf.scene.gbuffer import render_gbuffer

    pivot = object_pivot(scene, motion.object_id)
    s0, s1 = state_at(motion, 0.0, pivot), state_at(motion, 1.0, pivot)
    p1 = apply_state(scene, s1)
    g1, _ = render_gbuffer(scene, s1.camera, with_direct=False)
    p0 = apply_state(scene, s0)
    g0, _ = render_gbuffer(scene, s0.camera, with_direct=False)
    ids = moving_objects(motion)
    ks = {oid: scene._handles[scene.handle_of(oid)] for oid in ids}
    every = [k for v in ks.values() for k in v]

    def pooled(flows_masks):
        stats = [_mean_px(f, m) for f, m in flows_masks]
        n = sum(c for _, c in stats)
        return (sum(v * c for v, c in stats) / n if n else 0.0), n

    cam_px, _ = pooled([(motion_flow(g0, s0.camera, s1.camera, p0, p0), g0.hit & ~np.isin(g0.object_id, every)),
                        (motion_flow(g1, s1.camera, s0.camera, p1, p1), g1.hit & ~np.isin(g1.object_id, every))])
    objects = {}
    for oid, k in ks.items():
        px, n = pooled([(motion_flow(g0, s0.camera, s0.camera, p0, p1), np.isin(g0.object_id, k)),
                        (motion_flow(g1, s1.camera, s1.camera, p1, p0), np.isin(g1.object_id, k))])
        objects[oid] = {"px": px, "pixels": n}
    moved = np.linalg.norm(np.asarray(s1.light, np.float64).reshape(-1, 3) - np.asarray(s0.light, np.float64).reshape(-1, 3), axis=1)
    light = float(moved.max()) if moved.size else 0.0
    out = {"camera_px": cam_px, "objects": objects, "light_world": light, "light_scene_units": light / length_unit(scene)}
    if scene.point_lights:  # per movable point light (the largest is light_world)
        names = [s.name for s in scene.point_lights if s.movable]
        out["lights"] = {n: {"world": float(d), "scene_units": float(d) / length_unit(scene)} for n, d in zip(names, moved)}
    if motion.spots:  # per declared spot light: how far its position moves and its aim turns
        out["spots"] = {oid: {"world": float(np.linalg.norm(np.subtract(*trs))), "angle_deg": float(abs(angs[1] - angs[0])),
                              "scene_units": float(np.linalg.norm(np.subtract(*trs))) / length_unit(scene)}
                        for oid, trs, angs, _ in motion.spots}
    return out


def span_of(r, span: float) -> tuple:
    """((t0, t1), (a0, a1)): the middle ``span`` (a fraction in (0, 1]) of a declared range
    (rrf.scene.poses.MovableRange), crossed from its low corner side to its high one."""
    c_t, h_t = 0.5 * (r.translation[0] + r.translation[1]), 0.5 * span * (r.translation[1] - r.translation[0])
    c_a, h_a = 0.5 * (r.angle[0] + r.angle[1]), 0.5 * span * (r.angle[1] - r.angle[0])
    return (tuple(c_t - h_t), tuple(c_t + h_t)), (float(c_a - h_a), float(c_a + h_a))


SLIDE_SIZED = 0.3  # scene units: the slide the Cornell rooms' built-in ranges were sized for (animate.object_sweep)


def _slides(scene: LoadedScene, oid: str | None) -> bool:
    """Whether a built-in scene's own movable object takes the slide rule: undeclared (a static model),
    or declared with a range that holds the slide of SLIDE_SIZED (the Cornell rooms; the generated
    rooms' ranges are sized to their furniture and take the span rule instead)."""
    if oid is None:
        return False
    r = (getattr(scene, "movable", None) or {}).get(oid)
    if r is None:
        return True
    try:
        r.check((0.0, 0.0, SLIDE_SIZED * length_unit(scene)), 120.0 * SLIDE_SIZED)
    except ValueError:
        return False
    return True


def _object_motions(scene: LoadedScene, object_sweep: float, object_span: float) -> tuple:
    """(object id, translations, angles, others): a built-in scene's own movable object
    (SceneDefaults.movable) slides ``object_sweep`` scene units along z and turns 120 degrees per unit
    where its range was sized for that (:func:`_slides`); every other declared movable object
    (``scene.movable``) crosses the middle ``object_span`` of its range."""
    d, unit = scene.defaults, length_unit(scene)
    declared = getattr(scene, "movable", None) or {}
    own = d.movable[0] if d.movable and _slides(scene, d.movable[0]) else None
    spans = [(oid, *span_of(r, object_span), tuple(np.asarray(r.pivot, np.float64))) for oid, r in declared.items()
             if oid != own and not r.light]
    if own is not None:
        return own, ((0.0, 0.0, 0.0), (0.0, 0.0, object_sweep * unit)), (0.0, 30.0 * object_sweep / 0.25), tuple(spans)
    if spans:
        return spans[0][0], spans[0][1], spans[0][2], tuple(spans[1:])
    return None, ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), (0.0, 0.0), ()


def _spot_motions(scene: LoadedScene, object_span: float) -> tuple:
    """Each declared spot light (rrf.scene.spot_lights) crossing the middle ``object_span`` of its
    range, as :class:`Motion` ``spots``."""
    declared = getattr(scene, "movable", None) or {}
    return tuple((oid, *span_of(r, object_span), tuple(np.asarray(r.pivot, np.float64)))
                 for oid, r in declared.items() if r.light)


def _light_path(scene: LoadedScene, light_sweep: float) -> tuple:
    """(start, end) of the light: ``light_sweep`` scene units across x (and half that along z)
    through its box's centre, clipped to the box; a several-point-lights scene's movable lights each
    so in its own box (rrf.scene.point_lights.movable_boxes), as ((M, 3), (M, 3)) tuples."""
    from rrf.scene.point_lights import movable_boxes

    dl = np.array([light_sweep * length_unit(scene) / 2, 0.0, light_sweep * length_unit(scene) / 4])
    if not scene.point_lights:
        lb, c = scene.light_box, np.asarray(scene.defaults.light, np.float64)
        return tuple(np.clip(c - dl, lb[0], lb[1])), tuple(np.clip(c + dl, lb[0], lb[1]))
    boxes = list(movable_boxes(scene).values())
    ends = [[tuple(np.clip(b.mean(0) + sign * dl, b[0], b[1])) for b in boxes] for sign in (-1.0, 1.0)]
    return tuple(ends[0]), tuple(ends[1])


def default_motion(scene: LoadedScene, width: int, height: int, camera_sweep: float, light_sweep: float,
                   object_sweep: float, object_span: float = 0.8) -> Motion:
    """A sideways camera move, a light moving across its box (each movable point light across its
    own: :func:`_light_path`), and the scene's movable objects sliding and turning
    (:func:`_object_motions`); sweeps in scene units (rrf.scene.extent.length_unit), the camera and
    light clipped to their boxes."""
    d, unit = scene.defaults, length_unit(scene)
    o = np.asarray(d.camera_origin, np.float64)
    t = np.asarray(d.camera_target, np.float64)
    cb = scene.camera_box
    dx = np.array([camera_sweep * unit / 2, 0.0, 0.0])
    o0, o1 = np.clip(o - dx, cb[0], cb[1]), np.clip(o + dx, cb[0], cb[1])
    obj, trs, angs, others = _object_motions(scene, object_sweep, object_span)
    return Motion(
        cam_origin=(tuple(o0), tuple(o1)), cam_target=(tuple(t), tuple(t + np.array([0.05 * unit, 0.0, 0.0]))),
        light=_light_path(scene, light_sweep), object_id=obj, object_translation=trs, object_angle_deg=angs,
        up=tuple(d.camera_up), fov=float(d.camera_fov), width=width, height=height, others=others,
        spots=_spot_motions(scene, object_span),
    )
