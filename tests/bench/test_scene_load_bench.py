"""experiments.bench_scene_load (bench.scene_load): the synthetic XML scenes, the stage timings, the
report and figure of a debug run, and one-line errors for a section that cannot run."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from bench import scene_load as SL
from tests.paths import REPO


def test_the_synthetic_scene_is_deterministic_and_holds_what_it_says(tmp_path):
    a, b = SL.write_synthetic_scene(tmp_path / "a", 40), SL.write_synthetic_scene(tmp_path / "b", 40)
    assert open(a, "rb").read() == open(b, "rb").read()
    assert (tmp_path / "a" / "meshes_40" / "box_36.ply").read_bytes() == (tmp_path / "b" / "meshes_40" / "box_36.ply").read_bytes()
    text = open(a).read()
    assert text.count('type="ply"') == 10 + 1 and text.count('type="instance"') == 10
    assert text.count('<emitter type="point"') == 1
    assert json.loads((tmp_path / "a" / "scene_40.boxes.json").read_text()) == SL.ROOM_BOXES


def test_the_ply_writer_round_trips_through_mitsuba(tmp_path):
    from rrf.scene.backend import mitsuba_module

    mi = mitsuba_module()
    pos, nrm, tri = SL.box_mesh()
    SL.write_ply(tmp_path / "box.ply", pos * 0.5 + 1.0, tri, nrm)
    mesh = mi.load_dict({"type": "ply", "filename": str(tmp_path / "box.ply")})
    assert np.array_equal(np.array(mesh.vertex_positions_buffer()).reshape(-1, 3), (pos * 0.5 + 1.0).astype(np.float32))
    assert np.array_equal(np.array(mesh.faces_buffer()).reshape(-1, 3), tri)
    # outward winding: each triangle's geometric normal agrees with its vertices' normals
    p = pos[tri]
    face_n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert (np.einsum("ij,ij->i", face_n, nrm[tri[:, 0]]) > 0).all()


def test_the_object_count_matches_the_loaded_scene(tmp_path):
    from rrf.scene.load import load_scene

    for n in (1, 12, 37):
        assert len(load_scene("xml", SL.write_synthetic_scene(tmp_path, n)).object_ids) == SL.expected_object_count(n)


def test_fits_recover_a_known_exponent():
    rows = [{"shapes": n, "seconds": {s: {"median": 1e-4 * n ** (1.0 if s != "mitsuba_load" else 0.5)} for s in SL.STAGES}}
            for n in (10, 100, 1000)]
    f = SL.fits(rows)
    assert f["total"]["exponent"] == pytest.approx(1.0) and f["mitsuba_load"]["exponent"] == pytest.approx(0.5)


def _run(*args, timeout=300):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "experiments.bench_scene_load", *args], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_a_debug_run_writes_results_report_and_figure(tmp_path):
    out = tmp_path / "run"
    p = _run("preset=debug", "scene_load.counts=[4,30]", "progress=false", f"hydra.run.dir={out}")
    assert p.returncode == 0, p.stderr
    res = json.loads((out / "results.json").read_text())
    assert [r["shapes"] for r in res["rows"]] == [4, 30] and res["repeats"] == 2
    for r in res["rows"]:
        assert r["objects"] == SL.expected_object_count(r["shapes"]) == r["gbuffer"]["objects"]
        assert r["gbuffer"]["hits"] > 0 and r["gbuffer"]["objects_seen"] > 1 and r["gbuffer"]["again_s"] > 0
        for s in SL.STAGES:
            assert 0 <= r["seconds"][s]["min"] <= r["seconds"][s]["median"] <= r["seconds"][s]["max"]
            assert r["seconds"][s]["n"] == 2
        assert sum(r["seconds"][s]["median"] for s in SL.STAGES[:-1]) <= r["seconds"]["total"]["max"] * 1.5
    assert {"cpu_count", "platform", "loadavg_start", "loadavg_end"} <= set(res["machine"])
    assert set(res["fits"]) == set(SL.STAGES)
    report = (out / "report.md").read_text()
    assert "| 30 |" in report and "exponent p" in report and "Machine:" in report
    assert (out / "scene_load.png").stat().st_size > 1000


@pytest.mark.parametrize("override, message", [("scene_load.counts=[]", "scene_load.counts must be a non-empty list"),
                                               ("scene_load.repeats=0", "scene_load.repeats must be >= 1")])
def test_a_section_that_cannot_run_is_one_line_and_leaves_nothing(tmp_path, override, message):
    out = tmp_path / "run"
    p = _run("preset=debug", override, f"hydra.run.dir={out}", timeout=120)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], p.stderr
    assert not out.exists()
