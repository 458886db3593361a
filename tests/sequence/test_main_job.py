"""The main job end to end (``python -m experiments.animate preset=debug``): the docs/design.md metrics.json
contract, the report files, frame rates from the frames the sequence rendered, and no silent black
or NaN frame. A tiny training run keeps it short."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np



def test_main_job_debug_writes_the_contract(tmp_path):
    out = tmp_path / "anim"
    argv = [sys.executable, "-m", "experiments.animate", "preset=debug", f"animate.out_dir={out}",
            f"data.cache_dir={tmp_path / 'cache'}", f"hydra.run.dir={tmp_path / 'hydra'}", "camera.width=24",
            "camera.height=24", "animate.frames=8", "animate.n=4", "animate.reference_every=4", "animate.rerender_rounds=1"]
    proc = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for name in ("report.md", "sequence.mp4", "contact_sheet.png", "metrics.json"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    m = json.loads((out / "metrics.json").read_text())
    for key in ("n", "frames", "stage_ms", "effective_fps", "rrf_every_frame_fps", "mean_fail_fraction"):
        assert key in m, key
    assert m["n"] == 4 and len(m["frames"]) == 9
    kinds = [f["kind"] for f in m["frames"]]
    assert kinds == ["I", "B", "B", "B", "I", "B", "B", "B", "I"]
    checked = [f for f in m["frames"] if "relmse" in f]
    assert len(checked) >= 2
    for f in m["frames"]:
        assert f["ms"] > 0 and np.isfinite(f["ms"])
        if f["kind"] == "B":  # a B-frame's cost includes its share of the interval's motion flows
            assert f["flow_ms"] > 0 and np.isclose(f["ms"], f["flow_ms"] + f["reproject_ms"] + f["fallback_ms"], rtol=1e-6)
    for f in checked:
        assert np.isfinite(f["relmse"]) and np.isfinite(f["rrf_relmse"])
    for stage in ("gbuffer", "direct", "traversal", "rrf", "total"):
        assert {"median", "min", "max"} <= set(m["stage_ms"][stage])
    # Rates come from the frames shown: effective = frames / summed frame time.
    total_s = sum(f["ms"] for f in m["frames"]) / 1000.0
    assert np.isclose(m["effective_fps"], len(m["frames"]) / total_s, rtol=1e-6)
    assert 0.0 <= m["mean_fail_fraction"] <= 1.0
    # The rejection rules are on in the main job: the fast mode (rules off) is timed and scored from the same
    # run, its effective rate from the same I-frames and its own B-frames.
    fm = m["fast_mode"]
    i_s = sum(f["ms"] for f in m["frames"] if f["kind"] == "I") / 1000.0
    alt_s = sum(f["alt_ms"] for f in m["frames"] if f["kind"] == "B") / 1000.0
    assert np.isclose(fm["effective_fps"], len(m["frames"]) / (i_s + alt_s), rtol=1e-6)
    assert np.isfinite(fm["b_relmse"]) and np.isfinite(fm["shown_b_relmse"])
    assert "fast: silhouettes=mix" in (out / "report.md").read_text() and fm["silhouettes"] == "mix"
    # animate.rerender_rounds: both re-render paths timed on the run's own intervals, the same images
    rp = m["rerender_paths"]
    assert rp["rounds"] == 1 and set(rp["fixed_cost"]) == {"1", "600", "6000", "12000"}
    assert len(rp["intervals"]["one_launch"]) == len(rp["intervals"]["per_frame"])
    assert rp["intervals"]["max_abs_image_difference"] < 1e-4
    assert "## Re-render paths" in (out / "report.md").read_text()
    # No frame came out black: every shown frame has light where the scene is lit.
    from PIL import Image  # matplotlib's dependency

    for f in range(9):
        img = np.asarray(Image.open(out / "frames" / f"frame_{f:04d}.png"), np.float32)
        assert img.mean() > 5.0, f"frame {f} is (nearly) black"


MM_ROOM = "tests/data/scenes/scaled/room_s1000.xml"
MM_CRATE = "scene.movable=[{object:crate,translation:[[-250,0,-100],[150,0,300]],angle:[0,40]}]"


def _animate_mm(tmp_path, *extra):
    from tests.paths import REPO

    out = tmp_path / "anim"
    argv = [sys.executable, "-m", "experiments.animate", "scene=xml", f"scene.path={REPO / MM_ROOM}", MM_CRATE,
            "preset=debug", f"animate.out_dir={out}", f"data.cache_dir={tmp_path / 'cache'}",
            f"hydra.run.dir={tmp_path / 'hydra'}", "camera.width=24", "camera.height=24", "animate.frames=4",
            "animate.n=4", "animate.reference_every=4", *extra]
    return out, subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=900)


def test_main_job_on_a_scene_in_millimetres_moves_its_declared_object(tmp_path):
    """The declared crate of the millimetre room moves (its pose a model input), the camera and light
    move by the default sweeps in scene units (1,010 mm), and metrics.json and the report say by how
    many pixels: the same figures rrf.scene.motion.pixel_motion gives for the run's motion."""
    out, proc = _animate_mm(tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["moving"] == {"camera": True, "light": True, "object": "crate", "objects": ["crate"]}
    assert "pose_crate" in m["attributes"] and m["length_unit"] == 1010.0
    pm = m["pixel_motion"]
    assert pm["objects"]["crate"]["px"] > 2.0 and pm["objects"]["crate"]["pixels"] > 0 and pm["camera_px"] > 0.2
    assert abs(pm["light_scene_units"] - 0.3 * np.hypot(0.5, 1.0)) < 1e-6  # (sweep/2, 0, sweep/4) each way
    text = (out / "report.md").read_text()
    assert f"object crate moves by {pm['objects']['crate']['px']:.1f} px" in text and "follows" not in text


def test_main_job_refuses_a_span_outside_the_declared_range_in_one_line(tmp_path):
    out, proc = _animate_mm(tmp_path, "animate.object_span=1.5")
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "animate.object_span must be in (0, 1]" in lines[0], proc.stderr[-2000:]
    assert not out.exists()


def test_main_job_refuses_a_bad_sample_count_before_training(tmp_path):
    """render.environment_spp below 1: one line naming the key, before any training or output."""
    out, proc = _animate_mm(tmp_path, "render.environment_spp=0")
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "render.environment_spp must be an integer >= 1" in lines[0], proc.stderr[-2000:]
    assert not out.exists() and "rrf (" not in proc.stderr
