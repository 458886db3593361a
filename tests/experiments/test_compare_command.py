"""``python -m experiments.compare``: positional paths and keys, the printed numbers against
frames.metrics, the picture and its JSON, bad input ending in one line and no output, and the
documented compare lines composing as Hydra will run them."""
from __future__ import annotations

import json
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import OpenEXR
import pytest

from experiments.common import compose_jobs
from experiments.compare import keys_from_positional
from frames.exr import DIRECT, INDIRECT, RGB, unstack, write_frame
from frames.metrics import flip, psnr, relmse
from report.side_by_side import layout
from tests.experiments.test_documented_commands import PAGES, documented_commands
from tests.paths import REPO

H, W = 10, 14


def _channels(seed, size=(H, W), groups=("direct", "indirect")) -> dict:
    rng = np.random.default_rng(seed)
    d = rng.random((*size, 3)).astype(np.float32)
    i = 0.3 * rng.random((*size, 3)).astype(np.float32)
    ch = unstack(RGB, d + i)
    if "direct" in groups:
        ch.update(unstack(DIRECT, d))
    if "indirect" in groups:
        ch.update(unstack(INDIRECT, i))
    ch["Z"] = np.ones(size, np.float32)
    return ch


@pytest.fixture(scope="module")
def frames_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("frames")
    write_frame(d / "a.exr", _channels(1))
    write_frame(d / "ref.exr", _channels(2))
    write_frame(d / "small.exr", _channels(3, size=(H, W - 2)))
    write_frame(d / "no_indirect.exr", _channels(4, groups=("direct",)))
    nan = _channels(5)
    nan["G"][2, 3] = np.nan  # write_frame refuses NaN: write the raw file
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                 {k: np.ascontiguousarray(v) for k, v in nan.items()}).write(str(d / "nan.exr"))
    return d


def _start(args, cwd):
    return subprocess.Popen([sys.executable, "-m", "experiments.compare", *map(str, args)], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finish(proc):
    out, err = proc.communicate(timeout=120)
    return proc.returncode, out, err


def _table(stdout: str) -> dict:
    rows = {}
    for line in stdout.splitlines():
        parts = line.split()
        if parts and parts[0] in ("full", "direct", "indirect"):
            rows[parts[0]] = tuple(float(v) for v in parts[1:])
    return rows


def test_positional_paths_print_the_metrics_and_write_the_picture(frames_dir, tmp_path):
    from frames.exr import read_frame

    keys = tmp_path / "keys"
    keys.mkdir()
    procs = [_start([frames_dir / "a.exr", frames_dir / "ref.exr", "out=cmp.png"], tmp_path),
             _start([f"a={frames_dir / 'a.exr'}", f"ref={frames_dir / 'ref.exr'}"], keys)]
    (rc, out, err), (rc2, out2, err2) = map(_finish, procs)
    assert rc == 0 and rc2 == 0, err + err2
    a, ref = read_frame(frames_dir / "a.exr"), read_frame(frames_dir / "ref.exr")
    rows = _table(out)
    assert list(rows) == ["full", "direct", "indirect"] and _table(out2) == rows  # both forms alike
    rec = json.loads((tmp_path / "cmp.png.json").read_text())
    for group, names in (("full", RGB), ("direct", DIRECT), ("indirect", INDIRECT)):
        x, r = (np.stack([c[n] for n in names], -1) for c in (a, ref))
        want = (relmse(x, r), psnr(x, r), flip(x, r))
        assert rows[group] == pytest.approx(want, rel=1e-3)  # as printed (4-5 digits)
        got = rec["groups"][group]
        assert (got["relmse"], got["psnr"], got["flip"]) == pytest.approx(want, rel=1e-12)
    assert rec["a"] == str(frames_dir / "a.exr") and rec["ref"] == str(frames_dir / "ref.exr")
    lay = layout(H, W)
    assert iio.imread(tmp_path / "cmp.png").shape[:2] == (lay.height, lay.width)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cmp.png", "cmp.png.json", "keys"]
    assert list(keys.iterdir()) == []  # without out= nothing is written


def test_the_same_file_twice_gives_zero_error(frames_dir, tmp_path):
    rc, out, err = _finish(_start([frames_dir / "a.exr", frames_dir / "a.exr"], tmp_path))
    assert rc == 0, err
    assert all(row == (0.0, 100.0, 0.0) for row in _table(out).values()), out


BAD = {
    "missing_file": (["a.exr", "nope.exr"], "nope.exr: no such frame file"),
    "size": (["a.exr", "small.exr"], f"frame sizes differ: {{d}}/a.exr is {W}x{H}, {{d}}/small.exr is {W - 2}x{H}"),
    "group": (["a.exr", "no_indirect.exr"], "channel group 'indirect' (indirect.R, indirect.G, indirect.B) is in {d}/a.exr but missing from {d}/no_indirect.exr"),
    "nan": (["nan.exr", "ref.exr"], "channel 'G' contains NaN"),
    "one_path": (["a.exr"], "two frame files are needed"),
    "three_paths": (["a.exr", "ref.exr", "a.exr"], "compare takes two frame files (A.exr REF.exr), got 3"),
    "bad_suffix": (["a.exr", "ref.exr", "out=cmp.jpg"], "out must end in .png"),
    "unknown_key": (["a.exr", "ref.exr", "spp=4"], "unknown config key 'spp'"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_one_line_exit_2_and_nothing_written(frames_dir, tmp_path_factory, case):
    args, words = BAD[case]
    cwd = tmp_path_factory.mktemp(case)
    paths = [str(frames_dir / a) if a.endswith(".exr") else a for a in args]
    if not any(a.startswith("out=") for a in paths):
        paths.append("out=cmp.png")
    rc, out, err = _finish(_start(paths, cwd))
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("error: "), err
    assert words.format(d=frames_dir) in lines[0], lines[0]
    assert list(cwd.iterdir()) == []


@pytest.mark.parametrize("argv, expect", [
    (["A.exr", "REF.exr"], ["a=A.exr", "ref=REF.exr"]),
    (["A.exr", "REF.exr", "out=x.png"], ["a=A.exr", "ref=REF.exr", "out=x.png"]),
    (["a=A.exr", "REF.exr"], ["ref=REF.exr", "a=A.exr"]),
    (["runs/my frame,1.exr", "it's.exr"], ["a='runs/my frame,1.exr'", "ref='it\\'s.exr'"]),
    (["--cfg", "job", "A.exr", "REF.exr"], ["a=A.exr", "ref=REF.exr", "--cfg", "job"]),
    (["--info", "config", "A.exr"], ["a=A.exr", "--info", "config"]),
    (["--help"], ["--help"]),
])
def test_positional_paths_become_keys(argv, expect):
    assert keys_from_positional(argv) == expect


def test_quoted_paths_reach_the_config_unchanged():
    (cfg,) = compose_jobs("compare", keys_from_positional(["runs/my frame,1.exr", "it's.exr"]))
    assert (cfg.a, cfg.ref, cfg.out) == ("runs/my frame,1.exr", "it's.exr", None)


def test_the_documented_compare_lines_compose():
    lines = [(p, argv) for p in PAGES for c, argv in documented_commands(p.read_text()) if c == "compare"]
    assert any(p == REPO / "README.md" for p, _ in lines) and any(p.name == "design.md" for p, _ in lines)
    for page, argv in lines:
        (cfg,) = compose_jobs("compare", keys_from_positional(argv))
        assert cfg.a and cfg.ref, (page, argv)
