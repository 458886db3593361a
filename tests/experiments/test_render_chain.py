"""render_rrf's flow channels (next_*/prev_* keys) and out-of-box warnings, through the command line.

One tiny model with the small box's pose as an input; frame A (camera, pose) with fwd.* to frame B's
view, frame B with bwd.* back to A's. The flows must be the main job's (rrf.scene.motion.flows_between
on the G-buffers of the same two states) and agree with a projection by hand of A's G-buffer points
with B's camera; the pair must interpolate with few failed pixels; interpolate on a frame without the
flow names the commands that write one.
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from frames.exr import read_frame

TRAIN = ["preset=debug", "scene=cornell_box", "scene.movable_builtin=true", "data.width=16", "data.height=16",
         "data.spp=4", "data.train_lights=4", "data.train_cameras=1", "data.val_lights=1", "data.val_cameras=1",
         "data.test_lights=1", "data.test_cameras=1", "model.hidden=[4]", "train.iterations=2",
         "partition.max_leaves=1", "partition.max_depth=0"]
W, H = 24, 20
SIZE = [f"camera.width={W}", f"camera.height={H}", "render.repeats=1"]
VIEW_A = dict(origin=[0.0, 0.0, 3.9], target=[0.0, 0.0, 0.0], pose=([0.0, 0.0, 0.1], 10.0))
VIEW_B = dict(origin=[0.1, 0.05, 3.8], target=[0.02, 0.0, 0.0], pose=([0.0, 0.0, 0.14], 14.0))
LIGHT = [0.0, 0.6, 0.0]


def _list(v) -> str:
    return "[" + ",".join(f"{x:g}" for x in v) + "]"


def _pose(key: str, pose) -> str:
    t, a = pose
    return f"{key}=[{{object:small-box,translation:{_list(t)},angle:{a:g}}}]"


def _view(prefix: str, v) -> list[str]:
    return [f"{prefix}.origin={_list(v['origin'])}", f"{prefix}.target={_list(v['target'])}"]


def _cmd(module, *args):
    return [sys.executable, "-m", f"experiments.{module}", *map(str, args)]


def _run_all(cmds: dict, cwd) -> dict:
    """Start every command at once; name -> CompletedProcess-like (returncode, stdout, stderr)."""
    procs = {k: subprocess.Popen(c, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for k, c in cmds.items()}
    out = {}
    for k, p in procs.items():
        so, se = p.communicate(timeout=300)
        out[k] = subprocess.CompletedProcess(cmds[k], p.returncode, so, se)
    return out


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    d = tmp_path_factory.mktemp("chain")
    run = d / "run"
    proc = subprocess.run(_cmd("train_rrf", *TRAIN, f"data.cache_dir={d / 'cache'}", f"hydra.run.dir={run}"),
                          cwd=d, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    render = ["preset=debug", f"run_dir={run}", *SIZE, f"light={_list(LIGHT)}"]
    a = [*render, f"out={d / 'A.exr'}", *_view("camera", VIEW_A), _pose("pose", VIEW_A["pose"]),
         *_view("next_camera", VIEW_B), _pose("next_pose", VIEW_B["pose"])]
    b = [*render, f"out={d / 'B.exr'}", *_view("camera", VIEW_B), _pose("pose", VIEW_B["pose"]),
         *_view("prev_camera", VIEW_A), _pose("prev_pose", VIEW_A["pose"])]
    bad = {  # name -> (arguments, words of the one error line)
        "next_pose_range": ([*render, "next_pose=[{object:small-box,translation:[0,0,0.5],angle:0}]"], "next_pose: pose of small-box"),
        "prev_pose_object": ([*render, "prev_pose=[{object:large-box,angle:0}]"], "prev_pose for 'large-box': not a declared movable object"),
        "next_light_shape": ([*render, "next_light=[0,1]"], "next_light must be [x,y,z]"),
        "next_camera_degenerate": ([*render, "next_camera.target=[0,0,3.9]"], "next_camera: camera target equals its origin"),
    }
    cmds = {"A": _cmd("render_rrf", *a), "B": _cmd("render_rrf", *b),
            "far": _cmd("render_rrf", *render[:-1], "light=[5,5,5]", f"out={d / 'far.exr'}"),
            **{k: _cmd("render_rrf", *args, f"out={d / k}.exr") for k, (args, _) in bad.items()}}
    done = _run_all(cmds, d)
    for k in ("A", "B", "far"):
        assert done[k].returncode == 0, done[k].stderr[-3000:]
    done.update(_run_all({"interp": _cmd("interpolate", f"prev={d / 'A.exr'}", f"next={d / 'B.exr'}", "n=4", f"out_dir={d / 'bf'}"),
                          "no_flow": _cmd("interpolate", f"prev={d / 'B.exr'}", f"next={d / 'A.exr'}", "n=4",
                                          f"out_dir={d / 'nothing'}")}, d))
    return {"dir": d, "run": run, "done": done, "bad": bad}


def _flows(chain):
    a, b = read_frame(chain["dir"] / "A.exr"), read_frame(chain["dir"] / "B.exr")
    stack = lambda ch, p: np.stack([ch[f"{p}.{c}"] for c in "XYZ"], axis=-1)  # noqa: E731
    assert "bwd.X" not in a and "fwd.X" not in b  # each only the flow its neighbour was given for
    return stack(a, "fwd"), stack(b, "bwd")


def _states(mi, chain):
    """(scene, [(camera, poses (K, 4, 4), G-buffer)] of A and B) rendered in this process as the main job renders its I-frames."""
    from rrf.realtime.renderer import render_frame
    from rrf.realtime.runs import load_run
    from rrf.scene.camera import make_camera
    from rrf.scene.poses import set_poses

    scene, model, _ = load_run(chain["run"])
    out = []
    for v in (VIEW_A, VIEW_B):
        cam = make_camera(v["origin"], v["target"], scene.defaults.camera_up, scene.defaults.camera_fov, W, H)
        set_poses(scene, {"small-box": v["pose"]})
        fr = render_frame(scene, model, cam, np.asarray([LIGHT]))
        out.append((cam, scene.poses.copy(), fr.gbuffer))
    return scene, out


def test_flows_are_the_main_jobs_for_the_same_two_states(mi, chain):
    from rrf.scene.motion import State, flows_between

    fwd, bwd = _flows(chain)
    _, ((ca, pa, ga), (cb, pb, gb)) = _states(mi, chain)
    want_fwd, want_bwd = flows_between(ga, State(ca, np.asarray(LIGHT), {}), pa, gb, State(cb, np.asarray(LIGHT), {}), pb)
    np.testing.assert_allclose(fwd, want_fwd, atol=1e-4)
    np.testing.assert_allclose(bwd, want_bwd, atol=1e-4)
    assert np.abs(fwd[..., :2]).max() > 0.5  # the views differ: a real displacement


def _by_hand(cam, points):
    """Screen (x, y) px and view depth of world points with a pinhole camera, from its definition:
    forward = target - origin, right = forward x up, x right and y down from the frame's top left."""
    f = np.subtract(cam.target, cam.origin)
    f /= np.linalg.norm(f)
    r = np.cross(f, cam.up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    d = points - cam.origin
    x, y, z = d @ r, d @ u, d @ f
    tx = np.tan(np.radians(cam.fov) / 2)
    ty = tx * cam.height / cam.width
    return (1 + x / (z * tx)) * cam.width / 2, (1 - y / (z * ty)) * cam.height / 2, z


def test_forward_flow_matches_a_projection_by_hand(mi, chain):
    fwd, _ = _flows(chain)
    scene, ((ca, _, ga), (cb, _, _)) = _states(mi, chain)
    box = scene.object_index("small-box")
    pivot = scene.movable["small-box"].pivot

    def pose(t, deg):  # about the vertical axis through the box's rest centre, then the offset
        a = np.radians(deg)
        R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
        return R, pivot - R @ pivot + np.asarray(t)

    (Ra, ta), (Rb, tb) = pose(*VIEW_A["pose"]), pose(*VIEW_B["pose"])
    hit = ga.object_id >= 0
    p = ga.position.astype(np.float64)
    on_box = ga.object_id == box
    p[on_box] = (Rb @ (Ra.T @ (p[on_box] - ta).T)).T + tb  # carried from pose A to pose B
    x, y, z = _by_hand(cb, p)
    i, j = np.mgrid[0:H, 0:W]
    assert on_box.sum() > 5 and (hit & ~on_box).sum() > 50
    np.testing.assert_allclose(fwd[..., 0][hit], (x - (j + 0.5))[hit], atol=2e-3)
    np.testing.assert_allclose(fwd[..., 1][hit], (y - (i + 0.5))[hit], atol=2e-3)
    np.testing.assert_allclose(fwd[..., 2][hit], (z - ga.depth)[hit], atol=2e-4)


def test_the_chained_pair_interpolates_with_few_failed_pixels(chain):
    proc = chain["done"]["interp"]
    assert proc.returncode == 0, proc.stderr[-3000:]
    rec = json.loads((chain["dir"] / "bf" / "interpolate.json").read_text())
    assert [f["k"] for f in rec["frames"]] == [1, 2, 3]
    assert max(f["fail_fraction"] for f in rec["frames"]) < 0.05, rec["frames"]
    a = json.loads((chain["dir"] / "A.exr.json").read_text())
    assert a["next"]["camera"]["origin"] == VIEW_B["origin"] and a["next"]["poses"]["small-box"]["angle"] == 14.0
    assert "prev" not in a and a["extrapolated"] == {"light": False, "camera": False, "pose": {"small-box": False}}
    assert "warning" not in chain["done"]["A"].stderr


def test_a_light_outside_the_trained_box_warns_and_is_flagged(chain):
    proc = chain["done"]["far"]
    warnings = [ln for ln in proc.stderr.splitlines() if ln.startswith("warning: ")]
    assert warnings == ["warning: light [5,5,5] is outside the trained light box [[-0.5,0.35,-0.5],[0.5,0.75,0.5]]: "
                        "the RRF extrapolates"], proc.stderr[-2000:]
    rec = json.loads((chain["dir"] / "far.exr.json").read_text())
    assert rec["extrapolated"]["light"] is True and rec["extrapolated"]["camera"] is False
    assert (chain["dir"] / "far.exr").is_file()


def test_interpolate_without_the_flow_names_the_commands_that_write_it(chain):
    proc = chain["done"]["no_flow"]
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr[-2000:]
    assert "B.exr: missing channel 'fwd.X'" in lines[0]
    for words in ("experiments.render_rrf", "next_camera", "animate's frames/"):
        assert words in lines[0], lines[0]
    assert not (chain["dir"] / "nothing").exists()


@pytest.mark.parametrize("case", ["next_pose_range", "prev_pose_object", "next_light_shape", "next_camera_degenerate"])
def test_a_bad_neighbour_is_one_error_line_and_no_output(chain, case):
    proc, words = chain["done"][case], chain["bad"][case][1]
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: "), proc.stderr[-2000:]
    assert words in lines[0], lines[0]
    assert not (chain["dir"] / f"{case}.exr").exists() and not (chain["dir"] / f"{case}.exr.json").exists()
