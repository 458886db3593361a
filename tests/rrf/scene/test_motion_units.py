"""Motion in the scene's own units (rrf.scene.extent, rrf.scene.motion): a built-in room's unit is 1 and
its default motion is what it was in world units; an XML scene's unit follows its size, so the same
room at scales 1, 100 and 1000 (tests/data/scenes/scaled) moves by the same pixels; declared movable
objects move inside their ranges; pixel motion measured from flows against the analytic shift of a
sideways translation (dx / (depth tan(fov/2)) * W/2)."""
from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest

from tests.paths import DATA_DIR

SCALED = DATA_DIR / "scenes" / "scaled"
SCALES = (1, 100, 1000)


def _generator():
    spec = importlib.util.spec_from_file_location("make_scaled_rooms", SCALED / "make_scaled_rooms.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _room(s: int, declare: bool = True):
    from rrf.scene.load import load_scene
    from rrf.scene.poses import declare as declare_movable

    path = SCALED / f"room_s{s}.xml"
    sc = load_scene("xml", str(path))
    return declare_movable(sc, [json.loads((SCALED / f"room_s{s}.movable.json").read_text())] if declare else [])


def test_the_committed_rooms_are_the_generators_output(tmp_path):
    gen = _generator()
    for p in gen.write(tmp_path):
        assert p.read_text() == (SCALED / p.name).read_text(), f"{p.name}: rerun {SCALED / 'make_scaled_rooms.py'}"


def test_builtin_unit_is_one_and_its_default_motion_is_unchanged(mi):
    """The old formula, written out: sweeps in world units, the object sliding along z."""
    from rrf.scene.extent import length_unit
    from rrf.scene.load import load_scene
    from rrf.scene.motion import default_motion

    sc = load_scene("cornell_box")
    assert length_unit(sc) == 1.0
    m = default_motion(sc, 16, 12, 0.35, 0.3, 0.3)
    d, cb, lb = sc.defaults, sc.camera_box, sc.light_box
    o, t, lt = (np.asarray(v, np.float64) for v in (d.camera_origin, d.camera_target, d.light))
    dx, dl = np.array([0.175, 0.0, 0.0]), np.array([0.15, 0.0, 0.075])
    assert m.cam_origin == (tuple(np.clip(o - dx, cb[0], cb[1])), tuple(np.clip(o + dx, cb[0], cb[1])))
    assert m.cam_target == (tuple(t), tuple(t + np.array([0.05, 0.0, 0.0])))
    assert m.light == (tuple(np.clip(lt - dl, lb[0], lb[1])), tuple(np.clip(lt + dl, lb[0], lb[1])))
    assert (m.object_id, m.object_translation, m.object_angle_deg, m.others) == \
        ("small-box", ((0.0, 0.0, 0.0), (0.0, 0.0, 0.3)), (0.0, 0.3 * 120.0), ())


def test_xml_unit_follows_the_scene_and_the_motion_scales_with_it(mi):
    from rrf.scene.extent import length_unit
    from rrf.scene.motion import default_motion

    units, motions = {}, {}
    for s in SCALES:
        sc = _room(s)
        units[s] = length_unit(sc)
        motions[s] = default_motion(sc, 16, 16, 0.35, 0.3, 0.3)
    assert units[1] == 1.01  # the room's walls are grown 1 %
    for s in SCALES:
        assert units[s] == s * 1.01
        m, m1 = motions[s], motions[1]
        for a, b in ((m.cam_origin, m1.cam_origin), (m.cam_target, m1.cam_target), (m.light, m1.light),
                     (m.object_translation, m1.object_translation)):
            np.testing.assert_allclose(np.asarray(a), s * np.asarray(b), rtol=1e-6, atol=1e-9 * s)
        assert m.object_angle_deg == m1.object_angle_deg


def test_pixel_motion_is_the_same_at_every_scale(mi):
    """The issue's target: pixel motion equal within 1 % at scales 1, 100 and 1000 (measured: equal to
    1e-6, float32 rounding)."""
    from rrf.scene.motion import default_motion, pixel_motion

    pm = {s: pixel_motion(sc, default_motion(sc, 48, 48, 0.35, 0.3, 0.3)) for s in SCALES for sc in [_room(s)]}
    assert pm[1]["camera_px"] > 0.5 and pm[1]["objects"]["crate"]["px"] > 3.0
    for s in SCALES[1:]:
        assert pm[s]["camera_px"] == pytest.approx(pm[1]["camera_px"], rel=0.01)
        assert pm[s]["objects"]["crate"]["px"] == pytest.approx(pm[1]["objects"]["crate"]["px"], rel=0.01)
        assert abs(pm[s]["objects"]["crate"]["pixels"] - pm[1]["objects"]["crate"]["pixels"]) <= 2
        assert pm[s]["light_scene_units"] == pytest.approx(pm[1]["light_scene_units"], rel=1e-6)
        assert pm[s]["light_world"] == pytest.approx(s * pm[1]["light_world"], rel=1e-6)


def _expected_shift(g, dx: float, cam, mask) -> np.ndarray:
    from rrf.scene.camera import tan_half_fov

    tx, _ = tan_half_fov(cam)
    return (dx / (g.depth[mask].astype(np.float64) * tx)) * 0.5 * cam.width


@pytest.mark.parametrize("s", [1, 1000])
def test_pixel_motion_matches_the_analytic_shift_of_a_sideways_translation(mi, s):
    """Camera looking along -z: a sideways camera move (origin and target together) and, camera held,
    an object sliding along x shift every point by dx / (depth tan(fov/2)) * W/2 pixels."""
    from rrf.scene.gbuffer import render_gbuffer
    from rrf.scene.motion import Motion, apply_state, pixel_motion, state_at

    sc = _room(s)
    o, t, dx, W = np.array([0.0, -0.2, 3.4]) * s, np.array([0.0, -0.2, 0.0]) * s, 0.05 * s, 40
    cam_move = Motion(cam_origin=(tuple(o), tuple(o + [dx, 0, 0])), cam_target=(tuple(t), tuple(t + [dx, 0, 0])),
                      light=((0.0, 0.6 * s, 0.0),) * 2, width=W, height=W)
    obj_move = Motion(cam_origin=(tuple(o),) * 2, cam_target=(tuple(t),) * 2, light=((0.0, 0.6 * s, 0.0),) * 2,
                      object_id="crate", object_translation=((0.0, 0.0, 0.0), (dx, 0.0, 0.0)), width=W, height=W)
    crate = sc.object_index("crate")
    for motion, key in ((cam_move, "camera"), (obj_move, "crate")):
        gs = []
        for u in (0.0, 1.0):
            st = state_at(motion, u, np.zeros(3))
            apply_state(sc, st)
            gs.append((render_gbuffer(sc, st.camera, with_direct=False)[0], st.camera))
        masks = [g.hit if key == "camera" else g.object_id == crate for g, _ in gs]
        want = np.concatenate([_expected_shift(g, dx, cam, m) for (g, cam), m in zip(gs, masks)]).mean()
        pm = pixel_motion(sc, motion)
        got = pm["camera_px"] if key == "camera" else pm["objects"]["crate"]["px"]
        assert got == pytest.approx(want, rel=1e-3), key
    assert pm["objects"]["crate"]["pixels"] == sum(int(m.sum()) for m in masks)


def test_declared_objects_all_move_inside_their_ranges(mi):
    """Every object of scene.movable moves across the middle object_span of its range; its pivot is the
    declared rest pivot; a span outside (0, 1] is refused in one line."""
    from rrf.scene.load import load_scene
    from rrf.scene.motion import default_motion, object_pivot
    from rrf.scene.poses import declare
    from sequence.main_job import check_motion_range, check_settings, moving_parts

    boxes = {"light_box": [[-0.5, 1.5, 0.5], [0.5, 2.5, 1.5]], "camera_box": [[-1, 1, 3], [1, 2, 4]],
             "target_box": [[-0.5, 0, -0.5], [0.5, 0.5, 0.5]]}
    sc = declare(load_scene("xml", str(DATA_DIR / "two_boxes.xml"), **boxes), [
        {"object": "diffuse-cube", "translation": [[-0.2, 0, 0], [0.2, 0, 0]], "angle": [0, 0]},
        {"object": "plastic-cube", "translation": [[0, 0, 0], [0, 0, 0]], "angle": [-20, 40]}])
    m = default_motion(sc, 8, 8, 0.35, 0.3, 0.3, object_span=0.5)
    assert (m.object_id, m.object_translation, m.object_angle_deg) == \
        ("diffuse-cube", ((-0.1, 0.0, 0.0), (0.1, 0.0, 0.0)), (0.0, 0.0))
    (oid, trs, angs, pivot), = m.others
    assert (oid, trs, angs) == ("plastic-cube", ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), (-5.0, 25.0))
    np.testing.assert_array_equal(pivot, sc.movable["plastic-cube"].pivot)
    np.testing.assert_array_equal(object_pivot(sc, "plastic-cube"), sc.movable["plastic-cube"].pivot)
    assert moving_parts(m)["objects"] == ["diffuse-cube", "plastic-cube"]
    cfg = {"animate": {"camera_sweep": 0.35, "light_sweep": 0.3, "object_sweep": 0.3, "object_span": 1.0},
           "camera": {"width": 8, "height": 8}}
    check_motion_range(sc, cfg)  # the whole range is still inside it
    for bad in (0.0, 1.5):
        with pytest.raises(ValueError, match="object_span must be in") as e:
            check_settings({"n": 4, "reference_spp": 4, "object_span": bad})
        assert "\n" not in str(e.value)


def _movable_override(s: int) -> str:
    d = json.loads((SCALED / f"room_s{s}.movable.json").read_text())
    flat = lambda v: json.dumps(v).replace(" ", "")  # noqa: E731
    return f"scene.movable=[{{object:{d['object']},translation:{flat(d['translation'])},angle:{flat(d['angle'])}}}]"


@pytest.mark.slow
def test_the_same_room_trains_alike_at_every_scale(tmp_path):
    """The issue's scale test: preset=debug training of the room at scales 1, 100 and 1000 (its crate
    declared movable) gets the same attributes and leaf count and validation and test (unseen views)
    indirect relMSE within 10 % of scale 1's. Measured (2 loaded cores, about 45 s a scale): val 0.0861
    at all three, test 0.0773, 0.0772, 0.0772 (float32 rounding of the scaled inputs is the only
    difference; the poses are drawn alike at every scale, rrf.scene.poses.view_rng)."""
    import subprocess
    import sys

    from tests.paths import REPO

    metrics = {}
    for s in SCALES:
        run = tmp_path / f"run_s{s}"
        cmd = [sys.executable, "-m", "experiments.train_rrf", "scene=xml", f"scene.path={SCALED / f'room_s{s}.xml'}",
               _movable_override(s), "preset=debug", f"data.cache_dir={tmp_path / 'cache'}", f"hydra.run.dir={run}",
               "progress=false"]
        proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=900)
        assert proc.returncode == 0, proc.stderr[-2000:]
        metrics[s] = json.loads((run / "metrics.json").read_text())
    base = metrics[1]
    assert "pose_crate" in base["attributes"]
    for s in SCALES[1:]:
        m = metrics[s]
        assert m["attributes"] == base["attributes"] and m["num_partitions"] == base["num_partitions"]
        for k in ("val_relmse_indirect", "test_relmse_indirect"):
            assert m[k] == pytest.approx(base[k], rel=0.10), (s, k, m[k], base[k])


def test_training_poses_are_the_same_at_every_scale_and_unchanged_in_builtin_rooms(mi):
    """A view's pose stream (rrf.scene.poses.view_rng) is hashed in scene units: the same view of the
    room at scales 1, 100 and 1000 draws the same normalized pose; a built-in room (unit 1) hashes its
    world coordinates as they are (the old stream)."""
    import hashlib
    from types import SimpleNamespace

    from rrf.scene.poses import apply_view_pose, rest, view_rng

    def view(s):
        cam = SimpleNamespace(origin=np.array([0.1, -0.05, 3.3]) * s, target=np.array([-0.05, -0.3, -0.1]) * s)
        return SimpleNamespace(light=np.array([0.2, 0.6, 0.05]) * s, camera=cam)

    poses = {}
    for s in SCALES:
        sc = _room(s)
        poses[s] = apply_view_pose(sc, view(s))["pose_crate"]
        rest(sc)
    for s in SCALES[1:]:
        np.testing.assert_array_equal(poses[s], poses[1])
    v = view(1)
    raw = np.concatenate([v.light, v.camera.origin, v.camera.target]).astype(np.float64)
    old = np.random.default_rng(np.frombuffer(hashlib.sha256(raw.tobytes()).digest(), np.uint32))
    np.testing.assert_array_equal(view_rng(v).random(4), old.random(4))


@pytest.mark.parametrize("name, oid", [("plant", "book"), ("kitchen", "toaster")])
def test_generated_rooms_own_objects_cross_their_ranges(mi, name, oid):
    """The generated rooms' built-in ranges are sized to their furniture (the book slides 0.08, the
    toaster 0.12 along x), not to the Cornell rooms' slide: with ``scene.movable_builtin`` the main job
    moves them across the middle object_span of those ranges, inside them, and they move on screen."""
    from rrf.scene.load import load_scene
    from rrf.scene.motion import default_motion, pixel_motion, span_of
    from rrf.scene.poses import declare_from_config
    from sequence.main_job import check_motion_range

    sc = declare_from_config(load_scene(name), {"movable_builtin": True})
    m = default_motion(sc, 32, 32, 0.35, 0.3, 0.3)
    assert m.object_id == oid and (m.object_translation, m.object_angle_deg) == span_of(sc.movable[oid], 0.8)
    check_motion_range(sc, {"animate": {"camera_sweep": 0.35, "light_sweep": 0.3, "object_sweep": 0.3},
                            "camera": {"width": 32, "height": 32}})
    moved = pixel_motion(sc, m)["objects"][oid]
    assert moved["pixels"] > 0 and moved["px"] > 0.1
