"""Bad input through the command line of train_rrf, render_rrf, interpolate and animate (issue 6.2).

Every case runs the real command in a subprocess (``sys.executable -m experiments.NAME``) with an
empty working folder of its own, every output path pointing inside it, and checks: a non-zero exit,
exactly one ``error: ...`` line on stderr naming what is wrong, and an empty working folder
afterwards (no model, frame, JSON, Hydra record or run directory left behind).

Not repeated here (covered elsewhere): the reference command's bad input and override parsing
(test_foundation_cli.py), interpolate's missing flow channel, NaN, size mismatch, n=0 and bad
search parameters (test_reproject_cli.py), scene and box errors in-process (test_foundation_scenes.py).

All cases start at once (they are independent) after one tiny model has been trained on an XML
scene; on 2 idle cores the default cases take about 25 s.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from tests.paths import REPO

DATA = REPO / "tests" / "data"
XML_BOXES = [
    "scene.light_box=[[-1,1.5,0],[1,2.5,2]]",
    "scene.camera_box=[[-0.5,0.8,2.5],[0.5,1.2,3.5]]",
    "scene.target_box=[[-0.5,0.0,-0.5],[0.5,0.5,0.5]]",
]
# A training run shrunk below the debug preset: 4 views of 16x16 pixels, one leaf, 2 LM iterations.
TINY_TRAIN = [
    "preset=debug", "data.width=16", "data.height=16", "data.spp=4", "data.train_lights=2",
    "data.train_cameras=1", "data.val_lights=1", "data.val_cameras=1", "data.test_lights=1",
    "data.test_cameras=1", "model.hidden=[4]", "train.iterations=2", "partition.max_leaves=1",
    "partition.max_depth=0",
]
TINY_CAMERA = ["camera.width=8", "camera.height=8", "render.repeats=1"]


def _cmd(module: str, *args) -> list[str]:
    return [sys.executable, "-m", f"experiments.{module}", *map(str, args)]


def _one_error_line(stderr: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr[-3000:]
    assert lines[0].startswith("error: "), lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny model trained on a copy of tests/data/two_boxes.xml, and variants of its run dir:
    ``corrupt`` (model.npz cut in half), ``other`` (stored scene fingerprint of another scene) and
    ``changed`` (the model's XML file was edited after training)."""
    from rrf.model import checkpoint

    d = tmp_path_factory.mktemp("trained")
    xml = d / "scene.xml"
    shutil.copy(DATA / "two_boxes.xml", xml)
    proc = subprocess.run(
        _cmd("train_rrf", "scene=xml", f"scene.path={xml}", *XML_BOXES, *TINY_TRAIN,
             f"data.cache_dir={d / 'cache'}", f"hydra.run.dir={d / 'run'}"),
        cwd=d, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = d / "run"
    assert (run / "model.npz").is_file() and (run / "metrics.json").is_file()

    corrupt = d / "corrupt"
    shutil.copytree(run, corrupt)
    raw = (corrupt / "model.npz").read_bytes()
    (corrupt / "model.npz").write_bytes(raw[: len(raw) // 2])

    def rewrite(dst: Path, fingerprint=None, scene_path=None):
        shutil.copytree(run, dst)
        ck = checkpoint.load_checkpoint(dst / "model.npz")
        extra = dict(ck.meta["extra"])
        if scene_path is not None:
            extra["scene_config"] = dict(extra["scene_config"], path=str(scene_path))
        checkpoint.save_checkpoint(dst / "model.npz", ck.model, scene_name=ck.meta["scene_name"],
                                   scene_fingerprint=fingerprint or ck.meta["scene_fingerprint"], extra=extra)

    rewrite(d / "other", fingerprint="builtin:cornell_box:v1")
    changed_xml = d / "changed.xml"
    changed_xml.write_text(xml.read_text().replace('value="0.7, 0.2, 0.2"', 'value="0.2, 0.7, 0.2"'))
    assert changed_xml.read_text() != xml.read_text()
    rewrite(d / "changed", scene_path=changed_xml)
    return d


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    """I-frame files for interpolate: good ones, one without Z, one with an infinite flow value."""
    from frames.exr import buffers_to_channels, write_frame
    from reproject.synthetic import demo_scene
    import OpenEXR

    d = tmp_path_factory.mktemp("frames")
    prev, nxt = demo_scene(8, 12).frames()
    write_frame(d / "A.exr", buffers_to_channels(prev))
    write_frame(d / "B.exr", buffers_to_channels(nxt))
    ch = buffers_to_channels(prev)
    write_frame(d / "noZ_A.exr", {k: v for k, v in ch.items() if k != "Z"})
    bad = {k: np.ascontiguousarray(v, np.float32) for k, v in ch.items()}
    bad["fwd.X"] = bad["fwd.X"].copy()
    bad["fwd.X"][2, 3] = np.inf  # write_frame refuses it, so write the raw file
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, bad).write(str(d / "inf_A.exr"))
    return d


def _cases(t: Path, f: Path) -> dict:
    """name -> (module, args, words in the error line); ``{cwd}`` is the case's own empty folder."""
    train = ["hydra.run.dir={cwd}/run", "data.cache_dir={cwd}/cache", *TINY_TRAIN]
    xml = lambda name: ["scene=xml", f"scene.path={DATA / name}", *XML_BOXES]  # noqa: E731
    render = ["out={cwd}/frame.exr", *TINY_CAMERA]
    interp = ["out_dir={cwd}/out", "n=2"]
    anim = ["animate.out_dir={cwd}/anim", *TINY_CAMERA]
    return {
        # --- train_rrf
        "train_unknown_key": ("train_rrf", [*train, "data.bogus=1"], "unknown config key 'data.bogus'"),
        "train_data_spp_0": ("train_rrf", [*train, "data.spp=0"], "data.spp must be >= 1, got 0"),
        "train_no_lights": ("train_rrf", [*train, "data.train_lights=0"], "train needs at least one light"),
        "train_malformed_xml": ("train_rrf", [*train, *xml("malformed.xml")], "not a loadable Mitsuba scene"),
        "train_missing_xml": ("train_rrf", [*train, "scene=xml", "scene.path={cwd}/nope.xml", *XML_BOXES], "no such file"),
        "train_two_emitters": ("train_rrf", [*train, *xml("two_point_lights.xml")], "lies outside scene.light_box"),
        "train_no_emitter": ("train_rrf", [*train, *xml("no_emitter.xml")], "no point emitter"),
        "train_empty_box": ("train_rrf", [*train, "scene.light_box=[]"], "scene.light_box must be [[x0,y0,z0],[x1,y1,z1]]"),
        "train_inverted_box": ("train_rrf", [*train, "scene.target_box=[[1,0,0],[0,1,1]]"], "scene.target_box is inverted along x"),
        "train_bad_attribute": ("train_rrf", [*train, "model.attributes=[position,colour]"], "unknown attribute"),
        "train_bad_fov_range": ("train_rrf", [*train, "scene.fov_range=[50,10]"], "scene.fov_range must satisfy 0 < lo <= hi < 180"),
        "train_zero_width": ("train_rrf", [*train, "model.hidden=[0]"], "model sizes must be lists of positive widths"),
        "train_negative_relative_floor": ("train_rrf", [*train, "train.relative_floor=-0.5"],
                                          "train.relative_floor must be >= 0 (0: plain MSE), got -0.5"),
        "train_bad_optimizer": ("train_rrf", [*train, "train.optimizer=sgd"], "bad value for train.optimizer: Invalid value 'sgd', expected one of [adam, lm]"),
        # --- render_rrf
        "render_unknown_key": ("render_rrf", [*render, f"run_dir={t / 'run'}", "render.bogus=1"], "unknown config key 'render.bogus'"),
        "render_no_run_dir": ("render_rrf", render, "run_dir=DIR is required"),
        "render_empty_run_dir": ("render_rrf", [*render, "run_dir={cwd}/nothing"], "no model.npz"),
        "render_corrupt_model": ("render_rrf", [*render, f"run_dir={t / 'corrupt'}"], "corrupt RRF checkpoint"),
        "render_other_scene": ("render_rrf", [*render, f"run_dir={t / 'other'}"], "trained on another version of scene"),
        "render_changed_xml": ("render_rrf", [*render, f"run_dir={t / 'changed'}"], "trained on another version of scene"),
        "render_light_shape": ("render_rrf", [*render, f"run_dir={t / 'run'}", "light=[0,1]"], "light must be [x,y,z]"),
        "render_light_nan": ("render_rrf", [*render, f"run_dir={t / 'run'}", "light=[nan,1,0]"], "finite"),
        "render_light_colours": ("render_rrf", [*render, f"run_dir={t / 'run'}", "lights=[[0,2,1],[0.5,2,1]]", "light_colors=[[1,1,1]]"],
                                 "2 light positions but 1 light colours"),
        "render_zero_width": ("render_rrf", [f"run_dir={t / 'run'}", "out={cwd}/frame.exr", "camera.width=0"], "camera size must be at least 1x1"),
        # --- interpolate
        "interp_missing_z": ("interpolate", [*interp, f"prev={f / 'noZ_A.exr'}", f"next={f / 'B.exr'}"], "missing channel 'Z'"),
        "interp_inf_flow": ("interpolate", [*interp, f"prev={f / 'inf_A.exr'}", f"next={f / 'B.exr'}"], "'fwd.X' contains infinite values"),
        "interp_unknown_key": ("interpolate", [*interp, f"prev={f / 'A.exr'}", f"next={f / 'B.exr'}", "reproject.bogus=1"],
                               "unknown config key 'reproject.bogus'"),
        "interp_negative_n": ("interpolate", ["out_dir={cwd}/out", "n=-1", f"prev={f / 'A.exr'}", f"next={f / 'B.exr'}"], "n must be an integer >= 1"),
        # --- animate
        "animate_n_0": ("animate", [*anim, f"run_dir={t / 'run'}", "animate.n=0"], "animate.n must be >= 1, got 0"),
        "animate_reference_spp_0": ("animate", [*anim, f"run_dir={t / 'run'}", "animate.reference_spp=0"], "animate.reference_spp must be >= 1"),
        "animate_other_scene": ("animate", [*anim, f"run_dir={t / 'other'}"], "trained on another version of scene"),
        "animate_unknown_key": ("animate", [*anim, "animate.bogus=1"], "unknown config key 'animate.bogus'"),
        "animate_bad_fast_silhouettes": ("animate", [*anim, f"run_dir={t / 'run'}", "animate.fast_silhouettes=reject"],
                                         "animate.fast_silhouettes must be nearer or mix"),
        "animate_negative_rerender_rounds": ("animate", [*anim, f"run_dir={t / 'run'}", "animate.rerender_rounds=-1"],
                                             "animate.rerender_rounds must be >= 0"),
        "interp_bad_silhouettes": ("interpolate", [*interp, f"prev={f / 'A.exr'}", f"next={f / 'B.exr'}", "reproject.silhouettes=on"],
                                   "bad value for reproject.silhouettes: Invalid value 'on', expected one of [nearer, reject, mix]"),
    }


# Run by default (one or two per kind of bad input and command); the rest run with -m slow.
FAST = ["train_unknown_key", "train_data_spp_0", "train_two_emitters", "train_bad_attribute",
        "render_unknown_key", "render_corrupt_model", "render_changed_xml", "render_light_shape",
        "interp_unknown_key", "interp_missing_z", "interp_inf_flow", "animate_unknown_key", "animate_n_0"]
SLOW = [n for n in _cases(Path("t"), Path("f")) if n not in FAST]


def _start(cases: dict, names, tmp_path_factory) -> dict:
    procs = {}
    for name in names:
        module, args, _ = cases[name]
        cwd = tmp_path_factory.mktemp(name)
        argv = _cmd(module, *(a.replace("{cwd}", str(cwd)) for a in args))
        procs[name] = (cwd, subprocess.Popen(argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    return procs


def _collect(procs: dict) -> dict:
    out = {}
    for name, (cwd, p) in procs.items():
        so, se = p.communicate(timeout=300)
        out[name] = (cwd, p.returncode, so, se)
    return out


@pytest.fixture(scope="module")
def fast_results(trained, frames, tmp_path_factory):
    """Every default bad-input run and the two good runs, started at once, then collected."""
    cases = _cases(trained, frames)
    cases["good_render"] = ("render_rrf", [f"run_dir={trained / 'run'}", "out={cwd}/frame.exr", "light=[0,2,1]", *TINY_CAMERA], "")
    cases["good_interpolate"] = ("interpolate", ["out_dir={cwd}/out", "n=2", f"prev={frames / 'A.exr'}", f"next={frames / 'B.exr'}", "seed=5"], "")
    return _collect(_start(cases, FAST + ["good_render", "good_interpolate"], tmp_path_factory))


@pytest.fixture(scope="module")
def slow_results(trained, frames, tmp_path_factory):
    return _collect(_start(_cases(trained, frames), SLOW, tmp_path_factory))


def _check_bad(res, words):
    cwd, rc, _, stderr = res
    assert rc == 2, (rc, stderr[-3000:])
    line = _one_error_line(stderr)
    assert words in line, line
    assert sorted(p.name for p in cwd.iterdir()) == []  # no output, no run dir, no .hydra record


@pytest.mark.parametrize("name", FAST)
def test_bad_input_one_line_and_nothing_left(fast_results, trained, frames, name):
    _check_bad(fast_results[name], _cases(trained, frames)[name][2])


@pytest.mark.slow
@pytest.mark.parametrize("name", SLOW)
def test_more_bad_input_one_line_and_nothing_left(slow_results, trained, frames, name):
    _check_bad(slow_results[name], _cases(trained, frames)[name][2])


def test_good_runs_of_the_same_inputs_record_their_run(fast_results, trained, mi):
    """The model and frames the bad cases start from work; the records name backend, versions, seed
    and the resolved config (issue 6.3), render_rrf's with the scene its run was trained on."""
    from frames.exr import read_frame

    cwd, rc, _, stderr = fast_results["good_render"]
    assert rc == 0, stderr[-3000:]
    assert sorted(p.name for p in cwd.iterdir()) == ["frame.exr", "frame.exr.json", "frame.png"]
    ch = read_frame(cwd / "frame.exr", required=("R", "G", "B", "Z", "indirect.R"))
    assert all(np.isfinite(ch[c]).all() for c in ("R", "G", "B", "indirect.R"))
    import imageio.v3 as iio

    from frames.metrics import to_png_uint8

    np.testing.assert_array_equal(iio.imread(cwd / "frame.png"), to_png_uint8(np.stack([ch[c] for c in "RGB"], -1)))
    rec = json.loads((cwd / "frame.exr.json").read_text())
    assert rec["backend"] == mi.variant() and rec["jax_backend"] == "cpu" and rec["versions"]["jax"]
    assert rec["config"]["light"] == [0, 2, 1] and rec["config"]["seed"] == 0
    scene = rec["config"]["scene"]  # the run's XML scene, not the default section (cornell_box)
    assert scene["name"] == "xml" and scene["path"] == str(trained / "scene.xml")
    assert scene["light_box"] == [[-1, 1.5, 0], [1, 2.5, 2]] and scene["target_box"] == [[-0.5, 0.0, -0.5], [0.5, 0.5, 0.5]]

    cwd, rc, _, stderr = fast_results["good_interpolate"]
    assert rc == 0, stderr[-3000:]
    rec = json.loads((cwd / "out" / "interpolate.json").read_text())
    assert rec["backend"] == "cpu" and rec["seed"] == 5 and rec["versions"]["jaxlib"]
    assert rec["config"]["n"] == 2 and rec["config"]["reproject"]["eps1"] == rec["params"]["eps1"]
