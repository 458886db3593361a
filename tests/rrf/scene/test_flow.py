"""Motion flow (rrf.scene.flow) against re-rendered G-buffers: rays of camera t+1 through the flow's
landing positions must hit the carried surface points; background flow against Mitsuba's sensor."""
from __future__ import annotations

import numpy as np
import pytest

from rrf.scene.camera import make_camera, mitsuba_sensor_dict, pixel_centres, screen_directions
from rrf.scene.flow import OFFSCREEN, motion_flow
from rrf.scene.gbuffer import render_gbuffer, surface_attributes

W, H = 32, 24
CAM0 = dict(origin=(0.0, 0.0, 3.9), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=45.0, width=W, height=H)
# Translation, rotation and a rolled up vector.
CAM1 = dict(origin=(0.25, 0.1, 3.6), target=(0.05, -0.05, 0.0), up=(0.05, 1.0, 0.0), fov=45.0, width=W, height=H)


def _rot_y(deg: float, centre) -> np.ndarray:
    a = np.radians(deg)
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    M = np.eye(4)
    M[:3, :3] = R
    M[:3, 3] = np.asarray(centre) - R @ np.asarray(centre)
    return M


BOX_POSE = _rot_y(25.0, [0.335, -0.7, 0.38])
BOX_POSE[:3, 3] += [0.1, 0.0, 0.05]  # rotation about the small box's centre, then a translation


def _forward(cam):
    f = np.asarray(cam.target, np.float64) - np.asarray(cam.origin, np.float64)
    return f / np.linalg.norm(f)


@pytest.fixture(scope="module")
def scene(mi):
    """A private Cornell box: these tests move its small box."""
    from rrf.scene.load import load_scene

    return load_scene("cornell_box")


CASES = {
    "camera": (CAM1, None),
    "object": (CAM0, BOX_POSE),
    "both": (CAM1, BOX_POSE),
}


@pytest.fixture(scope="module", params=list(CASES))
def frames(request, scene):
    cam1_kw, pose = CASES[request.param]
    cam0, cam1 = make_camera(**CAM0), make_camera(**cam1_kw)
    scene.reset_poses()
    P0 = scene.poses.copy()
    g0, _ = render_gbuffer(scene, cam0, with_direct=False)
    P1 = P0.copy()
    if pose is not None:
        P1[scene.object_index("small-box")] = pose
        scene.set_pose("small-box", pose)
    np.testing.assert_array_equal(scene.poses, P1)
    g1, _ = render_gbuffer(scene, cam1, with_direct=False)  # re-rendered at t+1
    fwd = motion_flow(g0, cam0, cam1, P0, P1)
    bwd = motion_flow(g1, cam1, cam0, P1, P0)
    yield dict(case=request.param, cam0=cam0, cam1=cam1, P0=P0, P1=P1, g0=g0, g1=g1, fwd=fwd, bwd=bwd, scene=scene)
    scene.reset_poses()


def _carried(f):
    g0, P0, P1 = f["g0"], f["P0"], f["P1"]
    pos = g0.position.reshape(-1, 3).astype(np.float64)
    oid = np.maximum(g0.object_id.reshape(-1), 0)
    rel = P1[oid] @ np.linalg.inv(P0[oid])
    return np.einsum("nij,nj->ni", rel[:, :3, :3], pos) + rel[:, :3, 3]


def _visible_at_t1(f):
    """Hit pixels of frame t whose carried point camera t+1 sees, found independently of the flow
    by a ray straight from camera t+1 at the carried point."""
    if "visible" not in f:
        sc, cam1, g0 = f["scene"], f["cam1"], f["g0"]
        oid = g0.object_id.reshape(-1)
        carried = _carried(f)
        o1 = np.broadcast_to(np.asarray(cam1.origin, np.float64), carried.shape).copy()
        v = carried - o1
        dist = np.linalg.norm(v, axis=1)
        valid, _, _, t, _, hid, _ = surface_attributes(sc, o1, v / dist[:, None])
        f["visible"] = (oid >= 0) & valid & (np.abs(t - dist) < 1e-3) & (hid == oid)
    return f["visible"]


def test_flow_lands_on_the_carried_point(frames):
    f = frames
    sc, cam1, g0, fwd = f["scene"], f["cam1"], f["g0"], f["fwd"].reshape(-1, 3)
    assert f["fwd"].shape == (H, W, 3) and f["fwd"].dtype == np.float32 and np.isfinite(fwd).all()
    hit = g0.object_id.reshape(-1) >= 0
    oid = g0.object_id.reshape(-1)
    carried = _carried(f)
    o1 = np.broadcast_to(np.asarray(cam1.origin, np.float64), carried.shape).copy()
    land = pixel_centres(W, H).reshape(-1, 2) + fwd[:, :2]
    on_screen = (land[:, 0] >= 0) & (land[:, 0] < W) & (land[:, 1] >= 0) & (land[:, 1] < H)
    sel = _visible_at_t1(f) & on_screen
    assert sel.sum() > 0.6 * hit.sum()
    # The ray of camera t+1 through centre + fwd.xy.
    valid2, pos2, _, _, _, hid2, _ = surface_attributes(sc, o1, screen_directions(cam1, land))
    same = valid2 & (np.linalg.norm(pos2 - carried, axis=1) < 1e-3) & (hid2 == oid)
    assert same[sel].mean() > 0.98, f"{(~same[sel]).sum()} of {sel.sum()} visible points missed"
    # The hit's view depth at t+1 equals Z + fwd.Z.
    depth1 = (pos2 - o1) @ _forward(cam1)
    z = g0.depth.reshape(-1).astype(np.float64) + fwd[:, 2]
    np.testing.assert_allclose(depth1[sel & same], z[sel & same], atol=1e-4)
    if f["case"] != "camera":
        box = oid == sc.object_index("small-box")
        assert (sel & same & box).sum() > 10  # the moving object itself is checked


def test_background_flow_is_the_screen_motion_of_the_direction(mi, frames):
    import drjit as dr

    f = frames
    g0, cam1, fwd = f["g0"], f["cam1"], f["fwd"].reshape(-1, 3)
    bg = g0.object_id.reshape(-1) < 0
    assert bg.sum() > 50
    np.testing.assert_array_equal(fwd[bg, 2], 0.0)
    # Mitsuba's sensor at t+1 projects a far point along the same direction.
    d = g0.ray_dir.reshape(-1, 3)[bg].astype(np.float64)
    far = np.asarray(cam1.origin) + 1e4 * d
    it = dr.zeros(mi.Interaction3f, len(far))
    it.p = mi.Point3f(*far.T.astype(np.float32))
    ds, w = mi.load_dict(mitsuba_sensor_dict(cam1)).sample_direction(it, mi.Point2f(0.5, 0.5), True)
    inside = np.array(w).reshape(3, -1).max(0) > 0
    assert inside.sum() > 20
    uv = np.array(ds.uv, np.float64).reshape(2, -1).T
    centre = pixel_centres(W, H).reshape(-1, 2)[bg]
    np.testing.assert_allclose(fwd[bg][inside, :2], uv[inside] - centre[inside], atol=2e-3)
    if f["case"] == "object":  # static camera: background and static objects do not move
        static = g0.object_id.reshape(-1) != f["scene"].object_index("small-box")
        np.testing.assert_allclose(fwd[static], 0.0, atol=1e-4)
        assert np.abs(fwd[~static, :2]).max() > 0.5


def test_forward_then_backward_returns_to_the_pixel(frames):
    f = frames
    g0, g1, fwd, bwd = f["g0"], f["g1"], f["fwd"].reshape(-1, 3), f["bwd"]
    oid = g0.object_id.reshape(-1)
    centre = pixel_centres(W, H).reshape(-1, 2)
    land = centre + fwd[:, :2]
    li, lj = np.floor(land[:, 1]).astype(int), np.floor(land[:, 0]).astype(int)
    inside = (li >= 0) & (li < H) & (lj >= 0) & (lj < W)
    li, lj = np.clip(li, 0, H - 1), np.clip(lj, 0, W - 1)
    # visible in both: the carried point is visible at t+1 and the landing pixel sees its object
    both = inside & _visible_at_t1(f) & (g1.object_id[li, lj] == oid)
    assert both.sum() > 0.6 * (oid >= 0).sum()
    back = land + bwd[li, lj, :2]
    r = np.linalg.norm(back - centre, axis=1)[both]
    # The landing point is within half a pixel of the looked-up centre: residual ~ flow gradient.
    assert np.median(r) < 0.2 and (r < 0.5).mean() > 0.9 and r.max() < 1.5, np.percentile(r, [50, 90, 100])
    z0 = g0.depth.reshape(-1)[both]
    rel = np.abs(z0 + fwd[both, 2] + bwd[li, lj, 2][both] - z0) / z0
    assert np.median(rel) < 2e-3 and (rel < 5e-3).mean() > 0.9, np.percentile(rel, [50, 90, 100])


def test_pure_camera_translation_leaves_background_still(scene):
    scene.reset_poses()
    cam0 = make_camera(**CAM0)
    shift = np.array([0.3, -0.2, 0.4])
    cam1 = make_camera(np.add(CAM0["origin"], shift), np.add(CAM0["target"], shift), CAM0["up"], CAM0["fov"], W, H)
    g0, _ = render_gbuffer(scene, cam0, with_direct=False)
    fwd = motion_flow(g0, cam0, cam1, scene.poses, scene.poses)
    bg = g0.object_id < 0
    assert bg.sum() > 50
    assert np.abs(fwd[bg]).max() < 1e-4
    assert np.abs(fwd[~bg, :2]).max() > 0.5  # surfaces do move (parallax)
    # and a translation along the view axis only changes depth by that amount
    cam2 = make_camera(np.add(CAM0["origin"], [0, 0, -0.5]), np.add(CAM0["target"], [0, 0, -0.5]), CAM0["up"], CAM0["fov"], W, H)
    fz = motion_flow(g0, cam0, cam2, scene.poses, scene.poses)
    np.testing.assert_allclose(fz[~bg, 2], -0.5, atol=1e-5)


def test_points_behind_the_next_camera_go_far_off_screen(scene):
    scene.reset_poses()
    cam0 = make_camera(**CAM0)
    cam1 = make_camera((0.0, -0.3, 0.0), (0.0, -0.3, -1.0), (0, 1, 0), 45.0, W, H)  # inside the box
    g0, _ = render_gbuffer(scene, cam0, with_direct=False)
    fwd = motion_flow(g0, cam0, cam1, scene.poses, scene.poses).reshape(-1, 3)
    pos = g0.position.reshape(-1, 3).astype(np.float64)
    behind = (g0.object_id.reshape(-1) >= 0) & (((pos - cam1.origin) @ _forward(cam1)) <= 0)
    assert behind.sum() > 10
    assert np.isfinite(fwd).all()
    land = pixel_centres(W, H).reshape(-1, 2) + fwd[:, :2]
    assert (np.abs(land[behind]) > 0.5 * OFFSCREEN).any(axis=1).all()


def test_flow_kernel_compiles_once_per_frame_size(scene):
    """Cameras and object poses change every frame: the jitted flow program compiles once for a frame
    size (the main job's B-frames count the flows' time)."""
    from rrf.scene import flow

    cams = [make_camera(**{**CAM0, "origin": (0.05 * k, 0.0, 3.9)}) for k in range(4)]
    g = render_gbuffer(scene, cams[0], with_direct=False)[0]
    P = np.repeat(np.eye(4)[None], len(scene.poses), axis=0)
    motion_flow(g, cams[0], cams[1], P, P)
    before = flow._flow_kernel._cache_size()
    for k in range(1, 4):
        Q = P.copy()
        Q[-1] = _rot_y(5.0 * k, [0.3, -0.7, 0.4])
        motion_flow(g, cams[0], cams[k], P, Q)
    assert flow._flow_kernel._cache_size() == before
