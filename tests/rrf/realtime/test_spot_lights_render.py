"""A movable spot light end to end (rrf.scene.spot_lights): ``train_rrf`` of ``spot_room`` with its
spot declared in ``scene.movable`` trains on spot poses drawn in the declared range (the pose an
input); at unseen spot poses its indirect light is far closer to Mitsuba's than that of the model
trained with the spot fixed at rest; ``render_rrf`` takes the spot's pose per frame and refuses one
outside the range in one line (exit 2, no output)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.paths import REPO
from tests.rrf.realtime.tiny_runs import run_command

LIGHTS = REPO / "tests" / "data" / "scenes" / "lights"
MOVABLE = "scene.movable=[{object:spot,translation:[[-0.5,0,-0.5],[0.5,0,0.5]],angle:[-40,40]}]"
# unseen spot poses (offset m, angle deg) well away from rest, and the view they are seen from
POSES = [([0.4, 0.0, -0.3], 35.0), ([-0.45, 0.0, 0.35], -32.0), ([0.1, 0.0, 0.45], -20.0)]
MEDIUM = ["data.width=32", "data.height=32", "data.spp=128", "data.train_lights=12", "data.train_cameras=2",
          "data.val_lights=2", "data.val_cameras=1", "data.test_lights=2", "data.test_cameras=1",
          "partition.max_leaves=8", "partition.max_depth=3", "train.iterations=300"]


def _train(tmp, name: str, *extra) -> Path:
    args = [MOVABLE] if name == "spot_room" else []
    proc = run_command("train_rrf", "preset=debug", "scene=xml", f"scene.path={LIGHTS / (name + '.xml')}", *args, *extra,
                       f"data.cache_dir={tmp / 'cache'}", f"hydra.run.dir={tmp / name}", "progress=false", cwd=tmp)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return tmp / name


def _errors(movable_dir: Path, fixed_dir: Path) -> list[tuple[float, float]]:
    """(movable model's, fixed model's) indirect relMSE against Mitsuba's path-traced indirect light
    (512 spp, 24x24; its own noise about 1e-3 of these figures' scale) at each of POSES."""
    from frames.metrics import relmse
    from rrf.realtime.renderer import render_frame
    from rrf.realtime.runs import load_run
    from rrf.scene.camera import make_camera
    from rrf.scene.poses import set_poses
    from rrf.scene.reference import render_reference

    sm, mm, _ = load_run(str(movable_dir))
    sf, mf, _ = load_run(str(fixed_dir))
    cam = make_camera((0.0, 1.3, 1.9), (0.0, 0.6, -1.2), (0, 1, 0), 62.0, 24, 24)
    out = []
    for pose in POSES:
        set_poses(sm, {"spot": pose})
        try:
            ours = render_frame(sm, mm, cam, np.asarray(sm.light_position)[None], blend=0.0)
            ref = render_reference(sm, cam, 512, seed=5).indirect
        finally:
            sm.reset_poses()
        rest = render_frame(sf, mf, cam, np.asarray(sf.light_position)[None], blend=0.0)
        hit = ours.gbuffer.hit
        out.append((relmse(ours.indirect[hit], ref[hit]), relmse(rest.indirect[hit], ref[hit])))
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory, mi):
    if not mi.variant().startswith("llvm"):
        pytest.skip("fixed lights need a vectorised Mitsuba variant")
    tmp = tmp_path_factory.mktemp("spot")
    return tmp, _train(tmp, "spot_room"), _train(tmp, "spot_room_fixed")


def test_the_model_takes_the_spot_pose_drawn_in_its_range(runs):
    _, movable, fixed = runs
    m = json.loads((movable / "metrics.json").read_text())
    assert "pose_spot" in m["attributes"] and "light" not in m["attributes"]
    assert "pose_spot" not in json.loads((fixed / "metrics.json").read_text())["attributes"]


def test_training_views_draw_spot_poses_inside_the_range(mi, runs):
    """Each training view's spot pose (its pose columns) lies in [-1, 1], the views' poses differ, and
    the spot is back at rest after the view's trace."""
    from rrf.realtime.runs import load_run
    from rrf.scene.camera import make_camera
    from rrf.scene.training_data import View, view_samples

    scene, _, _ = load_run(str(runs[1]))
    cols = []
    for k in range(3):
        cam = make_camera((0.2 * k - 0.2, 1.3, 1.9), (0.0, 0.6, -1.2), (0, 1, 0), 60.0, 8, 8)
        cols.append(view_samples(scene, View(np.asarray(scene.light_position), cam, 0, k), 4, k)["pose_spot"][0])
        assert np.array_equal(scene.transform_of("spot"), np.eye(4))
    cols = np.asarray(cols)
    assert np.all(np.abs(cols) <= 1.0) and np.all(cols[:, 1] == 0.0)  # no vertical range: its column is 0
    assert len({tuple(c) for c in cols}) == 3


def test_unseen_spot_poses_beat_the_rest_pose_model(runs):
    """At debug sizes the movable spot's model is closer to Mitsuba at unseen poses than the model of
    the spot fixed at rest (measured: mean 0.011 against 0.023)."""
    tmp, movable, fixed = runs
    errs = np.asarray(_errors(movable, fixed))
    print("indirect relMSE (movable, fixed) per pose:", errs.tolist())
    assert errs[:, 0].mean() <= 0.6 * errs[:, 1].mean(), errs.tolist()


@pytest.mark.slow
def test_unseen_spot_poses_far_beat_the_rest_pose_model_at_a_medium_budget(mi, tmp_path):
    """24 views of 32x32 at 128 spp, 8 leaves: each unseen pose's indirect relMSE at most 0.35x the
    rest-pose model's (measured 0.06x-0.19x; the movable model 0.002-0.003)."""
    if not mi.variant().startswith("llvm"):
        pytest.skip("fixed lights need a vectorised Mitsuba variant")
    errs = np.asarray(_errors(_train(tmp_path, "spot_room", *MEDIUM), _train(tmp_path, "spot_room_fixed", *MEDIUM)))
    print("indirect relMSE (movable, fixed) per pose:", errs.tolist())
    assert np.all(errs[:, 0] <= 0.35 * errs[:, 1]), errs.tolist()


def test_render_rrf_takes_the_spot_pose_and_refuses_one_outside(runs, tmp_path):
    """The frame at a spot pose differs from the rest pose's; its record has the pose and the spot
    marked movable; a flow to a frame where only the spot moves is the camera's alone (zero here, up to float noise);
    a pose outside the range: one ``error:`` line, exit 2, no output."""
    from frames.exr import read_frame

    run_dir = runs[1]
    cam = ["camera.width=16", "camera.height=16", "render.repeats=1", "png=false"]
    outs = {}
    for name, pose in (("rest", "angle:0"), ("moved", "translation:[0.4,0,-0.3],angle:35")):
        outs[name] = tmp_path / f"{name}.exr"
        proc = run_command("render_rrf", f"run_dir={run_dir}", *cam, f"pose=[{{object:spot,{pose}}}]",
                           "next_pose=[{object:spot,angle:-20}]", f"out={outs[name]}", cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr[-3000:]
    rec = json.loads(Path(str(outs["moved"]) + ".json").read_text())
    assert rec["poses"]["spot"] == {"translation": [0.4, 0.0, -0.3], "angle": 35.0}
    assert [(lt["kind"], lt["movable"]) for lt in rec["lights"]] == [("spot", True)]
    a, b = read_frame(outs["rest"]), read_frame(outs["moved"])
    assert np.abs(np.asarray(a["R"]) - np.asarray(b["R"])).mean() > 1e-3
    assert max(np.abs(np.asarray(b[c])).max() for c in ("fwd.X", "fwd.Y")) < 1e-4  # pixels: float noise of the projection
    bad = tmp_path / "bad.exr"
    proc = run_command("render_rrf", f"run_dir={run_dir}", *cam, "pose=[{object:spot,angle:41}]", f"out={bad}",
                       cwd=tmp_path)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: "), lines
    assert "pose of spot" in lines[0] and "outside its declared range" in lines[0]
    assert not bad.exists() and not Path(str(bad) + ".json").exists()


@pytest.mark.slow
def test_the_main_job_moves_a_declared_spot_and_says_so(mi, tmp_path):
    """``animate`` on spot_room with its spot declared (25 frames, references every second): the model
    takes the spot's pose, the sequence moves the camera and the spot across the middle of its range
    (rrf.scene.motion spots), and the report and metrics.json say how far the spot moved and turned.
    The B-frames' relMSE stays within 2x the RRF renders' of the same frames (measured 1.54x): the
    beam sweeps 64 degrees, 11 per interval, and a B-frame cannot show light that neither I-frame
    has where the beam passes between them."""
    if not mi.variant().startswith("llvm"):
        pytest.skip("fixed lights need a vectorised Mitsuba variant")
    out = tmp_path / "anim"
    proc = run_command("animate", "preset=debug", "scene=xml", f"scene.path={LIGHTS / 'spot_room.xml'}", MOVABLE,
                       f"animate.out_dir={out}", f"data.cache_dir={tmp_path / 'cache'}",
                       f"hydra.run.dir={tmp_path / 'run'}", "progress=false", "animate.frames=25", "animate.reference_every=2",
                       cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["moving"]["camera"] and m["moving"]["objects"] == [] and m["moving"]["spots"] == ["spot"]
    assert m["movable"]["spot"]["light"] == "spot"
    spot = m["pixel_motion"]["spots"]["spot"]
    assert spot["world"] > 0 or spot["angle_deg"] > 0
    assert m["pixel_motion"]["camera_px"] > 1.0
    report = (out / "report.md").read_text()
    assert "spot light spot moves" in report and "stays at rest" not in report
    b = [f for f in m["frames"] if f["kind"] == "B" and "relmse" in f and "rrf_relmse" in f]
    assert len(b) >= 4 and np.mean([f["relmse"] for f in b]) <= 2.0 * np.mean([f["rrf_relmse"] for f in b])
