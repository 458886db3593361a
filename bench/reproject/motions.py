"""Scenario motions of the reprojection benchmark and their calibration to a screen speed.

Scenarios (light fixed): ``camera`` (the camera translates sideways, up and forward while turning),
``object`` (the scene's movable object slides and turns about its centre) and ``both``; ``light``
moves only the light (the glossy case). A motion's amplitude ``s`` (world units) is calibrated so
the maximum screen displacement between its two I-frames, measured from their flows, hits a target
in px.
"""
from __future__ import annotations

import numpy as np

SCENARIOS = ("camera", "object", "both")

# Motion directions per unit of amplitude s (world units); the motion runs from -s/2 to +s/2 about the
# scene's default camera and the object's rest pose, so every frame stays near the trained views.
CAM_ORIGIN_DIR = (1.0, 0.25, -0.5)  # sideways, up, forward
CAM_TARGET_DIR = (0.5, 0.1, 0.0)  # the target moves less: the camera also turns
OBJ_TRANSLATION_DIR = (-1.0, 0.0, 0.6)
OBJ_DEG_PER_UNIT = 60.0  # turn of the object about its centre per unit of amplitude


def scenario_motion(scene, kind: str, s: float, width: int, height: int, light_path=None, *, camera_offset):
    """rrf.scene.motion.Motion of scenario ``kind`` (camera | object | both | light) at amplitude ``s``,
    centred on the scene's default camera moved by ``camera_offset`` (``bench.camera_offset``: off the
    exactly symmetric pose, whose diagonal rays pass through the wall seams). The light stays at the
    scene's default unless ``light_path`` = (start, end) world positions."""
    from rrf.scene.motion import Motion

    if kind not in SCENARIOS + ("light", "static"):
        raise ValueError(f"unknown scenario {kind!r}; choose from {', '.join(SCENARIOS)}")
    d = scene.defaults
    o, t, l = (np.asarray(v, np.float64) for v in (d.camera_origin, d.camera_target, d.light))
    o = o + np.asarray(camera_offset, np.float64)
    pair = lambda x, dx: (tuple(x - 0.5 * dx), tuple(x + 0.5 * dx))
    cam = kind in ("camera", "both")
    obj = kind in ("object", "both")
    if obj and not d.movable:
        raise ValueError(f"scene {scene.name} has no movable object (scene defaults .movable)")
    zero = np.zeros(3)
    return Motion(
        cam_origin=pair(o, s * np.asarray(CAM_ORIGIN_DIR) if cam else zero),
        cam_target=pair(t, s * np.asarray(CAM_TARGET_DIR) if cam else zero),
        light=(tuple(l), tuple(l)) if light_path is None else tuple(tuple(float(v) for v in x) for x in light_path),
        object_id=d.movable[0] if obj else None,
        object_translation=pair(zero, s * np.asarray(OBJ_TRANSLATION_DIR)) if obj else ((0.0,) * 3, (0.0,) * 3),
        object_angle_deg=(-0.5 * OBJ_DEG_PER_UNIT * s, 0.5 * OBJ_DEG_PER_UNIT * s) if obj else (0.0, 0.0),
        up=tuple(d.camera_up), fov=float(d.camera_fov), width=int(width), height=int(height),
    )


def rest_pivot(scene, object_id):
    """Rotation centre of ``object_id``: its bounding-box centre at the rest pose."""
    from rrf.scene.motion import object_pivot

    if object_id is None:
        return None
    scene.reset_poses()
    return object_pivot(scene, object_id)


def flow_stats(fwd, z0, bwd, z1) -> dict:
    """Screen displacement between two I-frames from their flows, px: max and 99th percentile over
    surface pixels (finite depth) of both directions, and the max over background pixels."""
    mags, bg = [], [0.0]
    for f, z in ((fwd, z0), (bwd, z1)):
        m = np.hypot(f[..., 0], f[..., 1])
        hit = np.isfinite(z)
        mags.append(m[hit])
        if (~hit).any():
            bg.append(float(m[~hit].max()))
    allm = np.concatenate(mags) if mags else np.zeros(1)
    if allm.size == 0:
        allm = np.zeros(1)
    return {"max_px": float(allm.max()), "p99_px": float(np.percentile(allm, 99)), "bg_max_px": float(max(bg))}


def measure_displacement(scene, motion, pivot) -> dict:
    """flow_stats of a motion's two end states from their G-buffers (no lighting: cheap)."""
    from rrf.scene.motion import apply_state, flows_between, state_at
    from rrf.scene.gbuffer import trace_gbuffer

    s0, s1 = state_at(motion, 0.0, pivot), state_at(motion, 1.0, pivot)
    p0 = apply_state(scene, s0)
    g0 = trace_gbuffer(scene, s0.camera).gbuffer
    p1 = apply_state(scene, s1)
    g1 = trace_gbuffer(scene, s1.camera).gbuffer
    fwd, bwd = flows_between(g0, s0, p0, g1, s1, p1)
    return flow_stats(fwd, g0.depth, bwd, g1.depth)


def calibrate(scene, kind: str, target_px: float, width: int, height: int, steps: int = 5, tol: float = 0.02,
              s0: float = 0.1, *, camera_offset) -> tuple[float, dict]:
    """Amplitude s whose max screen displacement is ``target_px`` (secant steps on s); (s, stats)."""
    pivot = rest_pivot(scene, scene.defaults.movable[0] if kind in ("object", "both") else None)
    meas = lambda s: measure_displacement(scene, scenario_motion(scene, kind, s, width, height, camera_offset=camera_offset), pivot)
    s, st = s0, meas(s0)
    hist = [(0.0, 0.0), (s, st["max_px"])]
    for _ in range(max(0, steps)):
        if abs(st["max_px"] / target_px - 1.0) <= tol:
            break
        (sa, da), (sb, db) = hist[-2], hist[-1]
        s_new = sb + (target_px - db) * (sb - sa) / (db - da) if abs(db - da) > 1e-9 else sb * target_px / max(db, 1e-9)
        s_new = float(np.clip(s_new, 0.2 * sb, 5.0 * sb))
        s, st = s_new, meas(s_new)
        hist.append((s, st["max_px"]))
    scene.reset_poses()
    return float(s), st

