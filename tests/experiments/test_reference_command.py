"""The reference entry point ``python -m experiments.reference`` and its override checking
(experiments.common.check_overrides: Hydra's and OmegaConf's own errors as one line)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import imageio.v3 as iio

from frames.exr import DIRECT, INDIRECT, RGB, read_frame
from frames.metrics import to_png_uint8
from tests.paths import REPO

DATA = REPO / "tests" / "data"
CHANNELS = list(RGB) + list(DIRECT) + list(INDIRECT) + ["Z"]
XML_ARGS = [
    "scene.light_box=[[-1,1.5,0],[1,2.5,2]]",  # integers are fine in boxes
    "scene.camera_box=[[-0.5,0.8,2.5],[0.5,1.2,3.5]]",
    "scene.target_box=[[-0.5,0.0,-0.5],[0.5,0.5,0.5]]",
]


def _cmd(*args):
    return [sys.executable, "-m", "experiments.reference", *args]


def _run(args, cwd, timeout=240):
    # The package is installed editable: no PYTHONPATH, and a working folder outside the repo.
    return subprocess.run(_cmd(*args), cwd=cwd, capture_output=True, text=True, timeout=timeout)


def _check_output(tmp_path, proc, mi, scene_name, spp=16, size=32):
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ref.exr", "ref.exr.json", "ref.png"]  # nothing else (no Hydra dirs)
    ch = read_frame(tmp_path / "ref.exr", required=CHANNELS)
    for n in CHANNELS:
        assert ch[n].shape == (size, size)
    rgb = np.stack([ch[n] for n in RGB], -1)
    np.testing.assert_array_equal(iio.imread(tmp_path / "ref.png"), to_png_uint8(rgb))  # the preview is the frame's
    direct = np.stack([ch[n] for n in DIRECT], -1)
    indirect = np.stack([ch[n] for n in INDIRECT], -1)
    np.testing.assert_allclose(direct + indirect, rgb, rtol=1e-5, atol=1e-6)
    assert (rgb >= 0).all() and rgb.max() > 0.05 and (indirect > -1e-4).all()
    assert (ch["Z"] > 0).all()
    rec = json.loads((tmp_path / "ref.exr.json").read_text())
    assert rec["seconds"] > 0 and rec["spp"] == spp and rec["width"] == rec["height"] == size
    assert rec["backend"] == mi.variant()
    assert rec["versions"]["mitsuba"] == mi.__version__ and rec["versions"]["python"]
    assert rec["config"]["spp"] == spp and rec["config"]["scene"]["name"] == scene_name
    return ch, rec


@pytest.mark.parametrize(
    "name",
    ["cornell_box", pytest.param("cornell_glossy", marks=pytest.mark.slow), pytest.param("textured_room", marks=pytest.mark.slow)],
)
def test_reference_builtin_scene(tmp_path, mi, scenes, tiny_camera, name):
    proc = _run([f"scene={name}", "preset=debug", "out=ref.exr"], tmp_path)
    ch, rec = _check_output(tmp_path, proc, mi, name)
    # Z is the view depth of the scene's default camera (checked against a G-buffer of this process).
    from rrf.scene.gbuffer import render_gbuffer

    sc = scenes(name)
    d = sc.defaults
    g, _ = render_gbuffer(sc, tiny_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov, 32, 32), with_direct=False)
    np.testing.assert_allclose(ch["Z"], g.depth, rtol=1e-5)


def test_reference_xml_scene(tmp_path, mi):
    path = DATA / "two_boxes.xml"
    proc = _run(["scene=xml", f"scene.path={path}", *XML_ARGS, "preset=debug", "out=ref.exr"], tmp_path)
    ch, rec = _check_output(tmp_path, proc, mi, "xml")
    assert rec["config"]["scene"]["path"] == str(path)
    assert rec["config"]["scene"]["light_box"] == [[-1, 1.5, 0], [1, 2.5, 2]]
    z = ch["Z"]
    assert np.isposinf(z).any() and np.isfinite(z).mean() > 0.5  # background above the floor's horizon


BAD_RUNS = {
    "unknown_key": (["bogus=1"], "unknown config key 'bogus'"),
    "unknown_nested_key": (["camera.zoom=2"], "unknown config key 'camera.zoom'"),
    "spp_zero": (["spp=0"], "spp must be >= 1"),
    "spp_not_int": (["spp=abc"], "bad value for spp"),
    "unknown_scene": (["scene=sponza"], "unknown scene 'sponza'"),
    "missing_xml": (["scene=xml", "scene.path=missing.xml", *XML_ARGS], "no such file missing.xml"),
    "inverted_light_box": (["scene.light_box=[[0.5,0.7,0.5],[-0.5,0.3,-0.5]]"], "scene.light_box is inverted"),
    "xml_no_emitter": (["scene=xml", f"scene.path={DATA / 'no_emitter.xml'}", *XML_ARGS], "no point emitter"),
    "bad_suffix": (["out=ref.png"], "out must end in .exr"),
}


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory):
    """Start every bad-input run at once (they are independent), then collect them."""
    procs = {}
    for key, (args, _) in BAD_RUNS.items():
        cwd = tmp_path_factory.mktemp(key)
        # tiny render settings in case a bad input were accepted (the test would then fail fast)
        tiny = ["camera.width=4", "camera.height=4"] + ([] if any(a.startswith("spp=") for a in args) else ["spp=2"])
        out = [] if any(a.startswith("out=") for a in args) else ["out=ref.exr"]
        proc = subprocess.Popen(_cmd(*tiny, *args, *out), cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        procs[key] = (cwd, proc)
    results = {}
    for key, (cwd, p) in procs.items():
        stdout, stderr = p.communicate(timeout=240)
        results[key] = (cwd, p.returncode, stdout, stderr)
    return results


@pytest.mark.parametrize("key", list(BAD_RUNS))
def test_bad_input_exits_with_one_line_and_no_output(bad_runs, key):
    cwd, rc, stdout, stderr = bad_runs[key]
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert rc != 0
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error: ") and BAD_RUNS[key][1] in lines[0], lines[0]
    assert list(Path(cwd).iterdir()) == []  # no frame file, no JSON, no Hydra folders


# ---- override checking in-process (fast) -----------------------------------------------------


@pytest.mark.parametrize(
    "args, words",
    [
        (["bogus=1"], "unknown config key 'bogus'"),
        (["camera.zoom=2"], "unknown config key 'camera.zoom'"),
        (["spp.x=2"], "bad value for spp"),
        (["n=5"], "unknown config key 'n'"),  # a job key of another command (interpolate)
        (["scene=sponza"], "unknown scene 'sponza'; choose one of cornell_box"),
        (["preset=fast"], "unknown preset 'fast'"),
        (["camera.width=1.5"], "bad value for camera.width"),
        (["spp=null"], "bad value for spp"),
        (["scene.light_box=abc"], "bad value for scene.light_box"),
        (["spp=[1"], "bad override"),
    ],
)
def test_check_overrides_rejects(capsys, args, words):
    from experiments.common import check_overrides

    with pytest.raises(SystemExit) as e:
        check_overrides("reference", args)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("error: ") and words in err, err


def test_check_overrides_accepts_valid(capsys):
    from experiments.common import check_overrides

    check_overrides("reference", ["scene=xml", "scene.path=a.xml", "preset=debug", "spp=4", "camera.origin=[0,0,3]",
                     "scene.light_box=[[0,0,0],[1,1,1]]", "light=[0.1,0.5,0]", "hydra.run.dir=.", "+extra=1",
                     "camera.fov=30", "seed=3", "--multirun"])
    assert capsys.readouterr().err == ""
