"""Movable objects (rrf.scene.poses): declarations validated at load, pose attributes only where a
scene declares movable objects, poses outside the declared range refused (renderer API and
``render_rrf``), and a pose-aware model following a moved object where a static model extrapolates."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from rrf.model import checkpoint, ensemble, features, mlp, partition
from tests.paths import REPO

BOX = "small-box"
DECL = [{"object": BOX, "translation": [[0.0, 0.0, 0.0], [0.0, 0.0, 0.32]], "angle": [0.0, 40.0]}]


def _one_line(e):
    assert "\n" not in str(e.value).strip(), str(e.value)


def _scene(declare: bool):
    from rrf.scene.load import load_scene
    from rrf.scene.poses import declare as declare_movable

    sc = load_scene("cornell_box")
    return declare_movable(sc, DECL) if declare else sc


def test_pose_attribute_widths_and_order():
    att = features.as_attributes(["position", "light", "normal", "pose_b", "pose_a"])
    assert dict(att)["pose_a"] == 4
    arrays = {"position": np.zeros((5, 3)), "normal": np.zeros((5, 3)), "light": np.random.rand(5, 3),
              "diffuse": np.random.rand(5, 3), "pose_b": np.random.rand(5, 4), "pose_a": np.random.rand(5, 4)}
    names = [n for n, _ in features.select_attributes(arrays, all_diffuse=True)]
    assert names == ["position", "light", "to_light", "normal", "diffuse", "pose_a", "pose_b"]
    arrays["pose_a"] = np.zeros((5, 4))  # a pose that never changes is dropped like a constant attribute
    assert "pose_a" not in [n for n, _ in features.select_attributes(arrays, all_diffuse=True)]
    with pytest.raises(ValueError, match="unknown attribute"):
        features.as_attributes(["position", "pose_"])


def test_declaration_errors_are_one_line(mi):
    from rrf.scene.load import load_scene
    from rrf.scene.poses import declare

    sc = load_scene("cornell_box")
    with pytest.raises(ValueError, match="has no object 'teapot'") as e:
        declare(sc, [{"object": "teapot", "translation": [[0, 0, 0], [0, 0, 1]], "angle": [0, 0]}])
    _one_line(e)
    with pytest.raises(ValueError, match="empty range") as e:
        declare(sc, [{"object": BOX, "translation": [[0, 0, 0.2], [0, 0, 0.1]], "angle": [0, 10]}])
    _one_line(e)
    with pytest.raises(ValueError, match="empty range") as e:
        declare(sc, [{"object": BOX, "translation": [[0, 0, 0], [0, 0, 0]], "angle": [5, 5]}])
    _one_line(e)


def test_static_scene_keeps_attributes_and_data_key_and_declared_object_adds_its_pose(mi, tiny_camera):
    from rrf.scene.training_data import DataSpec, View, dataset_key, view_samples

    static, moving = _scene(False), _scene(True)
    spec = DataSpec(lights={"train": 1, "val": 1, "test": 1}, cameras={"train": 1, "val": 1, "test": 1},
                    width=12, height=10, spp=4, views_per_shard=8, seed=0)
    assert dataset_key(static, spec) == dataset_key(_scene(False), spec)
    assert dataset_key(moving, spec) != dataset_key(static, spec)  # the ranges are in the key
    view = View(np.array([0.0, 0.6, 0.0]), tiny_camera(width=12, height=10), 0, 0)
    a, b = view_samples(static, view, 4, 0), view_samples(moving, view, 4, 0)
    assert set(b) - set(a) == {"pose_" + BOX} and set(a) <= set(b)
    p = b["pose_" + BOX]
    assert p.shape == (len(b["target"]), 4) and np.all(np.abs(p) <= 1.0) and np.ptp(p, axis=0).max() == 0.0
    assert np.allclose(moving.poses, np.eye(4))  # restored after the trace
    assert np.array_equal(view_samples(moving, view, 4, 0)["pose_" + BOX], p)  # the view's pose is reproducible


def _random_posed_model(seed=0):
    att = features.as_attributes(["position", "light", "normal", "pose_" + BOX])
    rng = np.random.default_rng(seed)
    tree = partition.uniform_tree([-1, -1, -1], [1, 1, 1], 1)
    L, D = tree.num_leaves, features.total_width(att)
    params = mlp.init_stacked(jax.random.split(jax.random.PRNGKey(seed), L), D, (4,))
    f = lambda *s: rng.uniform(*s).astype(np.float32)  # noqa: E731
    return ensemble.RRFModel(tree, params, f(-0.1, 0.1, (L, D)), f(0.5, 1.0, (L, D)), f(0, 1, (L, 3)),
                             f(0.5, 1.5, (L,)), att, (4,), 2.0)


def test_pose_outside_the_declared_range_is_refused_by_the_renderer(mi, tiny_camera):
    from rrf.realtime.renderer import render_frame

    sc, model, cam = _scene(True), _random_posed_model(), tiny_camera(width=8, height=8)
    light = [[0.0, 0.6, 0.0]]
    fr = render_frame(sc, model, cam, light, poses={BOX: ([0.0, 0.0, 0.2], 20.0)})
    assert np.isfinite(fr.indirect).all() and fr.indirect.any()
    with pytest.raises(ValueError, match="outside its declared range") as e:
        render_frame(sc, model, cam, light, poses={BOX: ([0.0, 0.0, 0.5], 0.0)})
    _one_line(e)
    with pytest.raises(ValueError, match="outside its declared range"):
        render_frame(sc, model, cam, light, poses={BOX: ([0.0, 0.0, 0.1], 90.0)})
    with pytest.raises(ValueError, match="not a declared movable object") as e:
        render_frame(sc, model, cam, light, poses={"large-box": ([0.0, 0.0, 0.1], 0.0)})
    _one_line(e)


def test_subset_render_of_a_posed_model_equals_the_full_render_there(mi, tiny_camera):
    """The re-render path (pixels=) moves only the traced pixels' rows into the object's rest frame; its
    shaded pixels, the moved box's among them, equal the full render's."""
    from rrf.realtime import renderer

    sc, model, cam = _scene(True), _random_posed_model(), tiny_camera()
    light = [[0.0, 0.6, 0.0]]
    full = renderer.render_frame(sc, model, cam, light, poses={BOX: ([0.0, 0.0, 0.2], 20.0)})
    box = full.gbuffer.object_id == list(sc.object_ids).index(BOX)
    pixels = np.sort(np.concatenate([np.flatnonzero(box)[::2], np.arange(0, 480, 7)]))
    pixels = np.unique(pixels)
    assert box.reshape(-1)[pixels].sum() > 5 and renderer.subset_bucket(pixels.size, 480) < 480
    part = renderer.render_frame(sc, model, cam, light, pixels=pixels)
    np.testing.assert_allclose(part.rgb.reshape(-1, 3)[pixels], full.rgb.reshape(-1, 3)[pixels], rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(np.delete(part.rgb.reshape(-1, 3), pixels, axis=0), 0.0)


def test_render_rrf_refuses_a_pose_outside_the_range_and_writes_nothing(mi, tmp_path):
    sc = _scene(True)
    run = tmp_path / "run"
    checkpoint.save_checkpoint(run / "model.npz", _random_posed_model(), scene_name=sc.name,
                               scene_fingerprint=sc.fingerprint,
                               extra={"scene_config": {"name": "cornell_box", "movable_builtin": True}})
    out = tmp_path / "f.exr"
    argv = [sys.executable, "-m", "experiments.render_rrf", f"run_dir={run}", f"out={out}", "camera.width=8",
            "camera.height=8", "render.repeats=1", f"hydra.run.dir={tmp_path / 'h'}",
            f"pose=[{{object:{BOX},translation:[0,0,0.6],angle:10}}]"]
    proc = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "outside its declared range" in lines[0], proc.stderr[-2000:]
    assert not out.exists() and not Path(str(out) + ".json").exists()


def test_main_job_motion_outside_the_declared_range_is_an_error(mi):
    from sequence.main_job import check_motion_range

    cfg = {"animate": {"camera_sweep": 0.35, "light_sweep": 0.3, "object_sweep": 0.3}, "camera": {"width": 8, "height": 8}}
    sc = _scene(True)
    check_motion_range(sc, cfg)
    cfg["animate"]["object_sweep"] = 0.5
    with pytest.raises(ValueError, match="leaves the declared range") as e:
        check_motion_range(sc, cfg)
    _one_line(e)
    check_motion_range(_scene(False), cfg)  # a static model: nothing declared, nothing checked


@pytest.mark.slow
def test_pose_model_follows_a_moved_object_better_than_a_static_one(mi, tmp_path):
    """Small budget (24 views of 16x16 at 32 spp, 4 leaves of 8 units): the same views traced with the
    box at rest (static model) and at a pose drawn per view (pose model); both render the box moved to
    the end of the main job's sweep, against a 256-spp trace of that state. Measured: relMSE 0.55
    static against 0.027 pose; the margin asked for (2x) is far above the 256-spp reference's Monte
    Carlo noise. Slow (about 4 min on 2 loaded cores): a smaller budget (12 views of 10x10 at 16 spp,
    2 leaves) gave 0.089 static against 0.114 pose, too little data to learn the pose from."""
    from frames.metrics import relmse
    from rrf.realtime.renderer import render_frame
    from rrf.scene.camera import make_camera
    from rrf.scene.gbuffer import trace_gbuffer
    from rrf.scene.reference import trace_paths
    from rrf.scene.training_data import DataSpec, generate_split

    spec = DataSpec(lights={"train": 8, "val": 2, "test": 1}, cameras={"train": 3, "val": 2, "test": 1},
                    width=16, height=16, spp=32, views_per_shard=64, seed=3)
    models, scenes = {}, {}
    for kind in ("static", "pose"):
        sc = _scene(kind == "pose")
        tr, va = (generate_split(sc, spec, s, tmp_path / kind, progress=False) for s in ("train", "val"))
        att = features.select_attributes(tr.arrays, all_diffuse=sc.all_diffuse)
        models[kind] = ensemble.fit_rrf(features.assemble(tr.arrays, att), tr.target, features.assemble(va.arrays, att),
                                        va.target, att, hidden=(8,), optimizer="lm", lm_iterations=30, max_leaves=4,
                                        min_samples=32, max_depth=2, seed=0, progress=False)
        scenes[kind] = sc
    assert any(n.startswith("pose_") for n, _ in models["pose"].attributes)
    assert not any(n.startswith("pose_") for n, _ in models["static"].attributes)
    pose = ([0.0, 0.0, 0.3], 36.0)
    cam = make_camera([0.0, 0.0, 3.9], [0.0, -0.3, 0.0], [0, 1, 0], 30.0, 24, 24)
    light = np.array([0.0, 0.6, 0.0])
    sc = scenes["pose"]
    from rrf.scene.poses import set_poses

    set_poses(sc, {BOX: pose})
    sc.set_light(light)
    tv = trace_gbuffer(sc, cam)
    hit = tv.gbuffer.hit.reshape(-1)
    ref = trace_paths(sc, tv.origins[hit], tv.dirs[hit], 256, 11, -1) - trace_paths(sc, tv.origins[hit], tv.dirs[hit], 256, 11, 2)
    err = {}
    for kind in ("static", "pose"):
        s = scenes[kind]
        s.set_pose(BOX, sc.movable[BOX].transform(*pose))
        fr = render_frame(s, models[kind], cam, light[None])
        err[kind] = relmse(fr.indirect.reshape(-1, 3)[hit], ref)
    print("moved box: relMSE static", err["static"], "pose", err["pose"])
    assert err["pose"] < 0.5 * err["static"], err


def test_frame_matrix_of_a_moved_object_equals_a_per_pixel_reference(mi, tiny_camera):
    """The renderer's X (every pixel, on the device) of a posed G-buffer: the moved box's positions and
    normals in its rest frame, the pose as a constant column, every other column the G-buffer's, bit for
    bit against a plain per-pixel loop."""
    from rrf.realtime import renderer
    from rrf.scene import poses as posing
    from rrf.scene.gbuffer import trace_gbuffer

    sc, model, cam = _scene(True), _random_posed_model(), tiny_camera()
    posing.set_poses(sc, {BOX: ([0.0, 0.0, 0.2], 20.0)})
    g = trace_gbuffer(sc, cam).gbuffer
    cols = posing.pose_columns(sc, [n for n, _ in model.attributes])
    attrs = features.without(model.attributes, "light")
    X = np.asarray(renderer.frame_matrix(posing.model_inputs(sc, g, cols), attrs))
    k = sc.object_index(BOX)
    M = sc.poses[k]
    H, W = g.shape
    assert (g.object_id == k).sum() > 5
    ref = np.zeros((H * W, features.total_width(attrs)), np.float32)
    for i in range(H * W):
        p, n = g.position.reshape(-1, 3)[i], g.normal.reshape(-1, 3)[i]
        if g.object_id.reshape(-1)[i] == k:
            p = ((p.astype(np.float64) - M[:3, 3]) @ M[:3, :3]).astype(np.float32)
            n = (n.astype(np.float64) @ M[:3, :3]).astype(np.float32)
        ref[i] = np.concatenate([p, n, np.asarray(cols["pose_" + BOX], np.float32)])
    assert [n for n, _ in attrs] == ["position", "normal", "pose_" + BOX]
    np.testing.assert_array_equal(X, ref)
