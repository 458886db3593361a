"""``python -m experiments.interpolate``: round trip through frame files, and bad input leaving nothing behind."""
import json
import subprocess
import sys

import numpy as np
import OpenEXR
import pytest

import imageio.v3 as iio

from frames.exr import buffers_to_channels, read_frame, write_frame
from frames.metrics import to_png_uint8
from reproject.synthetic import demo_scene
from tests.paths import REPO

ROOT = REPO
H, W = 16, 24


def _cmd(*args):
    return subprocess.run([sys.executable, "-m", "experiments.interpolate", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def frames_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("frames")
    prev, nxt = demo_scene(H, W).frames()
    write_frame(d / "A.exr", buffers_to_channels(prev))
    write_frame(d / "B.exr", buffers_to_channels(nxt))
    small = demo_scene(8, 8).frames()[1]
    write_frame(d / "small_B.exr", buffers_to_channels(small))
    ch = buffers_to_channels(prev)
    ch["R"] = ch["R"].copy()
    ch["R"][3, 4] = np.nan  # write_frame refuses NaN, so write the raw file directly
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                 {k: np.ascontiguousarray(v, np.float32) for k, v in ch.items()}).write(str(d / "nan_A.exr"))
    return d


def test_round_trip_writes_b_frames_and_json(frames_dir, tmp_path):
    out = tmp_path / "out"  # one run (each start compiles JAX code); overrides of the reproject group too
    r = _cmd(f"prev={frames_dir / 'A.exr'}", f"next={frames_dir / 'B.exr'}", "n=3", f"out_dir={out}",
             "reproject.eps1=0.25", "reproject.init_dual=false", "reproject.iterations=5")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["b_1.exr", "b_1.png", "b_2.exr", "b_2.png", "interpolate.json"]
    rec = json.loads((out / "interpolate.json").read_text())
    assert rec["n"] == 3 and [f["k"] for f in rec["frames"]] == [1, 2]
    for f in rec["frames"]:
        assert set(f) >= {"k", "alpha", "ms", "fail_fraction"}
        assert f["alpha"] == pytest.approx(f["k"] / 3) and f["ms"] > 0 and 0 <= f["fail_fraction"] <= 1
    prev = read_frame(frames_dir / "A.exr")
    nxt = read_frame(frames_dir / "B.exr")
    for k in (1, 2):
        ch = read_frame(out / f"b_{k}.exr", required=("R", "G", "B", "fail"))
        assert ch["R"].shape == (H, W)
        assert set(np.unique(ch["fail"])) <= {0.0, 1.0}
        a = k / 3
        rgb = np.stack([ch[c] for c in "RGB"], -1)
        np.testing.assert_array_equal(iio.imread(out / f"b_{k}.png"), to_png_uint8(rgb))  # each B-frame's preview
        fade = np.stack([(1 - a) * prev[c] + a * nxt[c] for c in "RGB"], -1)
        assert np.isfinite(rgb).all() and not np.allclose(rgb, fade)  # motion was used, not a cross-fade
        assert ch["fail"].mean() == pytest.approx(rec["frames"][k - 1]["fail_fraction"])
    assert not any((ROOT / p).exists() for p in (".hydra", "outputs", "interpolate.log", "multirun"))
    p = rec["params"]  # the overrides reached the search
    assert (p["eps1"], p["init_dual"], p["iterations"], p["eps2"]) == (0.25, False, 5, 0.05)


def test_png_false_writes_no_previews(frames_dir, tmp_path):
    # ``++``: sets the key whether or not the schema declares it
    r = _cmd(f"prev={frames_dir / 'A.exr'}", f"next={frames_dir / 'B.exr'}", "n=2", f"out_dir={tmp_path / 'out'}",
             "++png=false", "reproject.iterations=3")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["b_1.exr", "interpolate.json"]


@pytest.mark.parametrize("case, expect", [
    ("missing_file", "no such frame file"),
    ("missing_channel", "missing channel 'fwd.X'"),
    ("nan", "NaN"),
    ("size_mismatch", "sizes differ"),
    ("n_zero", "n must be an integer"),
    ("n_text", "bad value for n"),
    ("bad_param", "eps1"),
])
def test_bad_input_exits_nonzero_with_one_line_and_no_output(frames_dir, tmp_path, case, expect):
    a, b = frames_dir / "A.exr", frames_dir / "B.exr"
    args = {"prev": a, "next": b, "n": "3"}
    extra = []
    if case == "missing_file":
        args["prev"] = frames_dir / "nope.exr"
    elif case == "missing_channel":
        args["prev"] = b  # B carries bwd.* only
    elif case == "nan":
        args["prev"] = frames_dir / "nan_A.exr"
    elif case == "size_mismatch":
        args["next"] = frames_dir / "small_B.exr"
    elif case == "n_zero":
        args["n"] = "0"
    elif case == "n_text":
        args["n"] = "three"
    elif case == "bad_param":
        extra = ["reproject.eps1=-1"]
    out = tmp_path / "out"
    r = _cmd(*(f"{k}={v}" for k, v in args.items()), f"out_dir={out}", *extra)
    assert r.returncode != 0
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and expect in lines[0], r.stderr
    assert not out.exists()
