"""The reprojection benchmark (experiments.bench_reproject) end to end at a tiny size: one camera-motion
scenario, n = 2, no ffmpeg, no FLIP; a throw-away RRF trained in a temporary folder; and the opt-in
farther fill of reproject (SearchParams(fill="farther")) that the benchmark reports beside the default."""
from __future__ import annotations

import json

import pytest
from tests.paths import CONFIG_DIR as CONFIG_DIR_PATH

CONFIG_DIR = str(CONFIG_DIR_PATH)

TINY = [
    "camera.width=48", "camera.height=48",
    "bench.scenarios=[camera]", "bench.run_speeds=[fast]", "bench.ns=[2]",
    # The camera inside the box (no void around it): at this size the screen-border band would dominate.
    "bench.camera_offset=[0.013,0.007,-0.7]",
    "bench.ablation=false", "bench.glossy=false", "bench.timing=false", "bench.aa_supersample=0",
    "bench.ffmpeg=false", "bench.flip=false", "bench.repeats=1", "bench.calibrate_steps=2",
    # A throw-away model (its accuracy does not matter: I-frames and ground truth share the renderer).
    "data.train_lights=2", "data.train_cameras=1", "data.val_lights=1", "data.val_cameras=1",
    "data.test_lights=1", "data.test_cameras=1", "data.width=8", "data.height=8", "data.spp=4",
    "model.hidden=[4]", "partition.max_depth=0", "partition.max_leaves=1", "train.iterations=5",
]


def _compose(overrides):
    from hydra import compose, initialize_config_dir

    import experiments.bench_reproject  # noqa: F401  (registers bench_reproject_schema)

    with initialize_config_dir(config_dir=CONFIG_DIR, version_base=None):
        return compose("bench_reproject", overrides=overrides)


@pytest.fixture(scope="module")
def bench_run(tmp_path_factory):
    import os

    from experiments.bench_reproject import run_bench

    work = tmp_path_factory.mktemp("bench")
    cwd = os.getcwd()
    os.chdir(work)  # the model cache (runs/models) and data cache (.cache) land in the temporary folder
    try:
        cfg = _compose(TINY)
        out = work / "out"
        result = run_bench(cfg, out, log=lambda *a: None)
    finally:
        os.chdir(cwd)
    return result, out


def test_outputs_and_structure(bench_run):
    result, out = bench_run
    for name in ("results.json", "results.csv", "summary.md", "plots/psnr_vs_n.png", "plots/psnr_vs_speed.png",
                 "plots/psnr_vs_ms.png", "plots/fail_vs_speed.png"):
        assert (out / name).is_file(), name
    assert not [p for p in out.rglob(".*") if p.is_file()], "temporary files left behind"
    data = json.loads((out / "results.json").read_text())
    assert {"rows", "summary", "cases", "targets", "config", "versions", "info"} <= set(data)
    assert data["info"]["backend"] in ("llvm_ad_rgb", "scalar_rgb") and data["versions"]["jax"]
    assert data["config"]["bench"]["ns"] == [2]
    methods = {r["method"] for r in data["rows"]}
    assert methods == {"bidirectional", "bidirectional_farther", "reverse", "splat", "crossfade"}  # no ffmpeg
    for r in data["rows"]:
        assert r["scenario"] == "camera" and r["n"] == 2 and r["k"] == 1 and r["alpha"] == 0.5
        assert r["ms_min"] <= r["ms"] <= r["ms_max"]
        assert 0.0 <= r["fail_fraction"] <= 1.0 and r["psnr"] > 0
        for key in ("psnr_off_edges", "psnr_inner", "edge_error_share", "border_error_share", "max_px"):
            assert key in r
    (case,) = data["cases"]
    assert case["flow_max_px"] > 0 and case["width"] == 48
    csv_lines = (out / "results.csv").read_text().splitlines()
    assert len(csv_lines) == 1 + len(data["rows"]) and "psnr" in csv_lines[0]
    md = (out / "summary.md").read_text()
    assert "| camera | fast |" in md and "Targets" in md


def test_bidirectional_beats_crossfade_on_camera_motion(bench_run):
    result, _ = bench_run
    psnr = {r["method"]: r["psnr"] for r in result["rows"]}
    assert psnr["bidirectional"] > psnr["crossfade"] + 1.0, psnr


def _grid(h, w):
    import numpy as np

    y, x = np.meshgrid(np.arange(h) + 0.5, np.arange(w) + 0.5, indexing="ij")
    return np.stack([x, y], -1)


@pytest.mark.parametrize("z0, expected", [(10.0, 0.0), (2.0, 1.0)])
def test_farther_fill_takes_the_search_that_ended_on_the_farther_surface(z0, expected):
    # No pixel converges (forward leaves the screen, backward diverges about an off-centre point): with
    # fill="farther" every pixel takes the colour of the direction whose search ended farther away.
    import numpy as np

    from frames.exr import FrameBuffers
    from reproject.interpolate import reproject_alpha
    from reproject.params import SearchParams

    h, w = 9, 11
    vb = np.zeros((h, w, 3), np.float32)
    vb[..., :2] = -2.5 * (_grid(h, w) - np.array([w / 2 + 0.25, h / 2 + 0.25]))
    vf = np.zeros((h, w, 3), np.float32)
    vf[..., 0] = 1e5
    prev = FrameBuffers(np.zeros((h, w, 3), np.float32), np.full((h, w), z0, np.float32), vf, None)
    nxt = FrameBuffers(np.ones((h, w, 3), np.float32), np.full((h, w), 4.0, np.float32), None, vb)
    params = SearchParams(dual=False, latest=False, fill="farther")
    f = reproject_alpha(prev, nxt, 0.5, params)
    assert f.fail.all()
    assert np.all(f.rgb == expected)
    with pytest.raises(ValueError, match="fill"):
        SearchParams(fill="nearest")
