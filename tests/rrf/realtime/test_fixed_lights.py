"""A scene with fixed lights end to end: ``train_rrf scene=xml`` of the Cornell box in millimetres
with its area luminaire needs no light box and gives a model without light input; ``render_rrf``
without ``light=`` renders its own lights, a subset render matches the whole frame at its pixels,
and ``light=`` is refused in one line (exit 2, no output)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.paths import REPO
from tests.rrf.realtime.tiny_runs import TINY, run_command

CORNELL_MM = REPO / "tests" / "data" / "scenes" / "lights" / "cornell_mm.xml"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("fixed_lights")
    proc = run_command("train_rrf", "scene=xml", f"scene.path={CORNELL_MM}", *TINY, f"data.cache_dir={d / 'cache'}",
                       f"hydra.run.dir={d / 'run'}", cwd=d)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return d / "run"


def test_trains_without_a_light_box_and_without_light_input(run_dir):
    m = json.loads((run_dir / "metrics.json").read_text())
    assert "light" not in m["attributes"] and "to_light" not in m["attributes"]
    assert np.isfinite(m["test_relmse_indirect"])


def test_render_rrf_renders_the_scenes_own_lights(run_dir, tmp_path):
    out = tmp_path / "f.exr"
    proc = run_command("render_rrf", f"run_dir={run_dir}", "camera.width=12", "camera.height=12", "render.repeats=1",
                       "render.direct_spp=2", "render.penumbra_spp=5", "render.environment_spp=3", f"out={out}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rec = json.loads(Path(str(out) + ".json").read_text())
    assert (rec["direct_spp"], rec["penumbra_spp"], rec["environment_spp"]) == (2, 5, 3)
    assert rec["num_lights"] == 1 and "light" not in rec["attributes"] and rec["portals"] == []
    bad = tmp_path / "g.exr"
    proc = run_command("render_rrf", f"run_dir={run_dir}", "camera.width=12", "camera.height=12", "light=[278,400,279]",
                       f"out={bad}", cwd=tmp_path)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: ") and "fixed lights" in lines[0]
    assert not bad.exists() and not Path(str(bad) + ".json").exists()
    proc = run_command("render_rrf", f"run_dir={run_dir}", "render.direct_spp=0", f"out={bad}", cwd=tmp_path)
    assert proc.returncode == 2 and "render.direct_spp must be an integer >= 1" in proc.stderr


def test_frame_direct_colour_and_subset(run_dir, mi):
    """The renderer's direct is the G-buffer's direct light (times the light colour); a subset render
    gives the whole frame's values at its pixels (the same per-pixel pattern)."""
    if not mi.variant().startswith("llvm"):
        pytest.skip("fixed lights need a vectorised Mitsuba variant")
    from rrf.realtime.renderer import render_frame
    from rrf.realtime.runs import load_run
    from rrf.scene.camera import make_camera
    from rrf.scene.gbuffer import render_gbuffer

    scene, model, _ = load_run(str(run_dir))
    d = scene.defaults
    cam = make_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov, 16, 16)
    light = np.asarray(scene.light_position)[None]
    fr = render_frame(scene, model, cam, light)
    _, direct = render_gbuffer(scene, cam)
    np.testing.assert_array_equal(fr.direct, direct)
    half = render_frame(scene, model, cam, light, colors=[[0.5, 0.5, 0.5]])
    np.testing.assert_allclose(half.direct, 0.5 * fr.direct, rtol=1e-6)
    np.testing.assert_allclose(half.indirect, 0.5 * fr.indirect, rtol=1e-5, atol=1e-7)
    pixels = np.arange(3, 256, 7)
    sub = render_frame(scene, model, cam, light, pixels=pixels)
    np.testing.assert_allclose(sub.direct.reshape(-1, 3)[pixels], fr.direct.reshape(-1, 3)[pixels], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(sub.indirect.reshape(-1, 3)[pixels], fr.indirect.reshape(-1, 3)[pixels], rtol=1e-4, atol=1e-6)
    with pytest.raises(ValueError, match="fixed lights"):
        render_frame(scene, model, cam, [[278.0, 400.0, 279.0]])
