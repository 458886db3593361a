"""experiments.bench_stages (bench.stages): the section's checks, the rows' arithmetic, the table with
the paper's rows, a tiny run and a refused one."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest
from omegaconf import OmegaConf

from bench import stages as S
from tests.paths import REPO


def _section(**kw):
    base = {"scenes": ["cornell_box", "plant"], "budgets": {"plant": "reduced"}, "budget_sections": {"reduced": {}},
            "reference_scene": "cornell_box", "target_ratio": 3.0, "target_model_mb": 30.0}
    return OmegaConf.create({**base, **kw})


def test_section_checks():
    S.check_section(_section())
    for kw, words in [({"scenes": ["nope"]}, "unknown or no scene"), ({"scenes": []}, "unknown or no scene"),
                      ({"reference_scene": "kitchen"}, "must be one of bench.scenes"),
                      ({"budgets": {"plant": "huge"}}, "bench.budgets.plant: unknown budget 'huge'")]:
        with pytest.raises(ValueError, match=words):
            S.check_section(_section(**kw))
    assert S.scene_budget(_section(), "plant") == "reduced" and S.scene_budget(_section(), "cornell_box") == "default"


def test_xml_rows_are_checked():
    S.check_section(_section(), ["study"])
    for rows, words in [(["plant"], "repeat a scene's name"), (["a", "a"], "repeat a scene's name")]:
        with pytest.raises(ValueError, match=words):
            S.check_section(_section(), rows)
    with pytest.raises(ValueError, match="bench.budgets.study: unknown budget 'huge'"):
        S.check_section(_section(budgets={"study": "huge"}), ["study"])


def test_rows_and_table():
    def frames(total):
        return [{"gbuffer": 1.0, "direct": 2.0, "traversal": 3.0, "rrf": 4.0, "total": t} for t in total]

    models = {n: {"model_bytes": b, "num_partitions": L, "budget": "default", "training": {}}
              for n, b, L in [("cornell_box", 100_000, 30), ("plant", 2_500_000, 60)]}
    rows = S.stage_rows({"cornell_box": frames([10.0, 20.0, 30.0]), "plant": frames([50.0, 40.0, 60.0])}, models, "cornell_box")
    by = {r["scene"]: r for r in rows}
    assert by["cornell_box"]["fps"] == pytest.approx(50.0) and by["plant"]["over_reference"] == pytest.approx(2.5)
    assert by["plant"]["model_mb"] == pytest.approx(2.5) and by["plant"]["leaves"] == 60
    assert by["plant"]["ms"]["total"]["min"] == 40.0 and by["plant"]["ms"]["total"]["max"] == 60.0
    table = S.format_table(rows, 512, 512, "cornell_box")
    assert "| plant | default | 1 | 2 | 3 | 4 | 50 | 20 | 2.5 | 60 | 2.50x |" in table
    assert "| paper: Plant | paper | - | 5.1 | 2.52 | 23.1 | 30.7 | 32.6 | 66.77 | - | - |" in table
    assert len([ln for ln in table.splitlines() if ln.startswith("| paper: ")]) == len(S.PAPER_ROWS) == 5


def test_tiny_run(tmp_path, monkeypatch, mi):
    from hydra import compose, initialize_config_dir

    from experiments import config as _schema  # noqa: F401

    monkeypatch.chdir(tmp_path)  # the model cache (runs/models) and the data inside the test's folder
    with initialize_config_dir(config_dir=str(REPO / "configs"), version_base=None):
        cfg = compose(config_name="bench_stages", overrides=[
            "preset=debug", "bench.scenes=[cornell_box,cornell_glossy]", "+bench.budgets.cornell_glossy=debug",
            "camera.width=16", "camera.height=12", "render.repeats=2", f"data.cache_dir={tmp_path / 'data'}"])
    res = S.run_stages(cfg, str(tmp_path / "out"))
    rec = json.loads((tmp_path / "out" / "results.json").read_text())
    assert [r["scene"] for r in rec["rows"]] == ["cornell_box", "cornell_glossy"] and rec["width"] == 16
    for r in rec["rows"]:
        assert set(r["ms"]) == set(S.STAGES) and all(r["ms"][s]["n"] == 2 for s in S.STAGES)
        assert r["fps"] == pytest.approx(1e3 / r["ms"]["total"]["median"]) and r["leaves"] >= 1 and r["budget"] == "debug"
    assert rec["rows"][0]["over_reference"] == pytest.approx(1.0)
    assert "| paper: Kitchen |" in (tmp_path / "out" / "stages.md").read_text() and res["rows"][0]["meets_ratio"]
    # the second run finds both models in the cache
    res2 = S.run_stages(cfg, str(tmp_path / "out2"))
    assert all(r["training"]["loaded_from_cache"] for r in res2["rows"])


def test_tiny_run_with_an_xml_scene(tmp_path, monkeypatch, mi):
    """An XML scene's row (named by its file stem) beside the reference scene, its movable object
    declared by scene.movable; the built-in scene's model stays without it."""
    from hydra import compose, initialize_config_dir

    from experiments import config as _schema  # noqa: F401

    xml = REPO / "tests" / "data" / "scenes" / "scaled" / "room_s1.xml"
    monkeypatch.chdir(tmp_path)
    with initialize_config_dir(config_dir=str(REPO / "configs"), version_base=None):
        cfg = compose(config_name="bench_stages", overrides=[
            "preset=debug", "bench.scenes=[cornell_box]", f"bench.xml_scenes=[{xml}]",
            "scene.movable=[{object:crate,translation:[[-0.25,0,-0.1],[0.15,0,0.3]],angle:[0,40]}]",
            "camera.width=16", "camera.height=12", "render.repeats=2", f"data.cache_dir={tmp_path / 'data'}"])
    res = S.run_stages(cfg, str(tmp_path / "out"))
    by = {r["scene"]: r for r in res["rows"]}
    assert list(by) == ["cornell_box", "room_s1"] and all(r["leaves"] >= 1 for r in by.values())
    assert "| room_s1 | default |" in (tmp_path / "out" / "stages.md").read_text()
    attrs = {d.name.split("-")[0]: json.loads((d / "metrics.json").read_text())["attributes"]
             for d in (tmp_path / "runs" / "models").iterdir()}
    assert "pose_crate" in attrs["xml"] and not any(a.startswith("pose") for a in attrs["cornell_box"])


def test_a_scene_over_the_caps_is_refused_with_nothing_left(tmp_path):
    run = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "experiments.bench_stages", "preset=debug", "backend.memory_gb=0.0001",
                        f"data.cache_dir={tmp_path / 'data'}", f"hydra.run.dir={run}"],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2 and len(lines) == 1 and "training data is estimated at up to" in lines[0], p.stderr[-2000:]
    assert not run.exists() and not (tmp_path / "data").exists() and not (tmp_path / "runs").exists()


def test_bad_scene_is_refused_with_nothing_left(tmp_path):
    run = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "experiments.bench_stages", "bench.scenes=[cornell_box,nope]",
                        f"hydra.run.dir={run}"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2 and len(lines) == 1 and "bench.scenes" in lines[0] and "nope" in lines[0], p.stderr[-2000:]
    assert not run.exists()
