"""Sweeps (configs/sweep/*.yaml as Hydra multiruns), launchers, and experiments.gather's results table."""
import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from bench import results as R
from report import summary as S
from bench import sweeps as W
from experiments import gather as G

from .sweep_records import TRAIN, write_records
from tests.paths import REPO

ROOT = REPO
SWEEPS = sorted(p.stem for p in (ROOT / "configs" / "sweep").glob("*.yaml"))


def _compose(config_name, overrides):
    from hydra import compose, initialize_config_dir


    import experiments.bench_reproject  # noqa: F401  (registers bench_reproject_schema)
    import experiments.bench_scaling  # noqa: F401  (registers scaling_schema)
    import experiments.config  # noqa: F401

    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base=None):
        return compose(config_name=config_name, overrides=list(overrides), return_hydra_config=True)


def _jobs(cfg):
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    params = cfg.hydra.sweeper.params or {}
    parsed = OverridesParser.create().parse_overrides([f"{k}={v}" for k, v in params.items()])
    return [list(j) for j in BasicSweeper.split_arguments(parsed, None)[0]]


def _entry(name):
    return "bench_reproject" if name.startswith("bframes") else "train_rrf"


@pytest.mark.parametrize("name", SWEEPS)
def test_sweep_configs_compose_into_valid_jobs(name):
    cfg = _compose(_entry(name), [f"+sweep={name}"])
    assert str(cfg.hydra.mode) == "RunMode.MULTIRUN"
    assert cfg.hydra.sweep.dir.startswith("runs/sweeps/")
    jobs = _jobs(cfg)
    assert len(jobs) >= 4
    for job in (jobs[0], jobs[-1]):  # every key of a job exists in the schema and composes
        c = _compose(_entry(name), [f"+sweep={name}", *job])
        for ov in job:
            key, val = ov.lstrip("+").split("=", 1)
            if "/" not in key:
                assert OmegaConf.select(c, key) is not None, ov


def test_sweeps_cover_the_issue_axes():
    axes = {}
    for name in SWEEPS:
        for job in _jobs(_compose(_entry(name), [f"+sweep={name}"])):
            for ov in job:
                k, v = ov.split("=", 1)
                axes.setdefault(k, set()).add(v)
    assert {"[10,5]", "[20,10]", "[40,20]", "[64,32]"} <= axes["model.hidden"]
    assert len(axes["partition.error_threshold"]) >= 3 and len(axes["partition.max_leaves"]) >= 3
    optims = {OmegaConf.load(ROOT / "configs" / "sweep" / "optim" / f"{o}.yaml").train.optimizer for o in axes["+sweep/optim"]}
    assert optims == {"lm", "adam"}
    assert len(axes["data.spp"]) >= 3 and len(axes["data.train_lights"]) >= 3
    assert {f"[{n}]" for n in range(2, 9)} <= axes["bench.ns"]
    assert len(axes["reproject.iterations"]) >= 3
    assert {v.lower() for v in axes["reproject.init_dual"]} == {v.lower() for v in axes["reproject.init_latest"]} == {"true", "false"}


def test_check_overrides_lets_sweeps_and_launchers_through(capsys):
    from experiments.common import check_overrides

    check_overrides("train_rrf", ["-m", "+sweep=rrf_small", "hydra/launcher=local", "hydra/launcher=joblib",
                     "model.hidden=[10,5],[20,10]", "train.optimizer=lm,adam", "+sweep/optim=lm_25", "backend.devices=2"])
    with pytest.raises(SystemExit):
        check_overrides("train_rrf", ["+sweep=nope"])
    assert "unknown sweep 'nope'" in capsys.readouterr().err


def test_launcher_configs():
    cfg = _compose("train_rrf", ["+sweep=rrf_small", "hydra/launcher=local"])
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher") and cfg.hydra.launcher.n_jobs == 2
    slurm = OmegaConf.load(ROOT / "configs" / "hydra" / "launcher" / "slurm.yaml")
    assert list(slurm.defaults) == ["submitit_slurm"] and slurm.gpus_per_node >= 1  # plugin optional: not composed


def test_gather_builds_one_table_with_config_columns(tmp_path):
    write_records(tmp_path)
    res = G.run([str(tmp_path), f"out={tmp_path / 'results.csv'}", f"figures={tmp_path / 'fig'}"], log=lambda m: None)
    rows = R.read_table(res["table"])
    kinds = {k: sum(r["kind"] == k for r in rows) for k in {r["kind"] for r in rows}}
    assert kinds["train"] == len(TRAIN) + 1  # sweep runs + bench_rrf's budget
    assert kinds["path_tracer"] == 8 and kinds["stage"] == 5 and kinds["rrf_frame"] == 1
    assert kinds["bframe"] == 2 * 3 * 4 and kinds["bframe_timing"] == 2
    assert kinds["scaling"] == 6 and kinds["render"] == 1 and kinds["interpolate"] == 2
    header = next(csv.reader(open(res["table"])))
    for col in ("model.hidden", "partition.max_leaves", "train.optimizer", "data.spp", "reproject.iterations",
                "frame_ms", "relmse", "flip", "model_bytes", "train_s", "overrides"):
        assert col in header, col
    assert not any(c.startswith("hydra") for c in header)
    tr = sorted(R.select(rows, kind="train", source=tuple(str(p) for p in (tmp_path / "sweep").rglob("metrics.json"))),
                key=lambda r: r["model_bytes"])
    assert [r["model.hidden"] for r in tr] == ["[10,5]", "[20,10]", "[40,20]", "[64,32]"]
    assert [r["hidden"] for r in tr] == ["10-5", "20-10", "40-20", "64-32"]
    assert tr[1]["frame_ms"] == 4.0 and tr[1]["total_ms"] == 4.3 and tr[1]["data_spp"] == 32 and tr[1]["spp"] == 256
    assert tr[0]["overrides"] == "model.hidden=[10,5] train.optimizer=adam"
    bf = R.select(rows, kind="bframe", method="bidirectional")
    assert {r["reproject.iterations"] for r in bf} == {1, 3} and {r["n"] for r in bf} == {2, 4}
    assert set(res["figures"]) == {"trade_cornell_box", "size_time_cornell_box", "trade_cornell_glossy",
                                   "size_time_cornell_glossy", "bframes_cornell_box", "scaling", "bframe_trade_cornell_box"}
    assert all(Path(f).stat().st_size > 1000 for f in res["figures"].values())
    # the JSON table holds the same rows
    res2 = G.run([str(tmp_path / "sweep"), f"out={tmp_path / 't.json'}", "figures=none"], log=lambda m: None)
    assert len(json.loads(Path(res2["table"]).read_text())) == len(TRAIN) + 4 and not res2["figures"]


def test_pareto_front_and_loglog_fit():
    x = [3.0, 4.0, 6.0, 9.0, float("nan")]
    y = [0.30, 0.10, 0.12, 0.05, 0.01]
    assert S.pareto_front(x, y) == [0, 1, 3]
    f = S.loglog_fit([1, 2, 4, 8], [3 * v ** 1.5 for v in (1, 2, 4, 8)])
    assert math.isclose(f["exponent"], 1.5, rel_tol=1e-9) and math.isclose(f["coef"], 3.0, rel_tol=1e-9) and f["r2"] > 0.999
    assert S.loglog_fit([1], [1])["exponent"] is None
    pts = R.bframe_points([{"kind": "bframe", "scene": "s", "method": "bidirectional", "n": 4, "psnr": p, "ms": 1.0,
                            "reproject.iterations": 3} for p in (30.0, 32.0)])
    assert len(pts) == 1 and pts[0]["psnr"] == 31.0 and pts[0]["label"] == "bidirectional m=3 pdl"


def test_flatten_and_cells():
    assert R.flatten({"a": {"b": 1, "c": [1, 2]}, "d": None}) == {"a.b": 1, "a.c": "[1,2]", "d": None}
    assert [R.parse_cell(v) for v in ("", "3", "2.5", "true", "[1,2]", "adam")] == [None, 3, 2.5, True, "[1,2]", "adam"]
    assert R.hidden_label("[20,10]") == "20-10"


def test_gather_errors(tmp_path, capsys):
    assert G.main([str(tmp_path)]) == 2
    assert "no run records" in capsys.readouterr().err
    assert G.main(["bogus=1"]) == 2
    assert "unknown option 'bogus'" in capsys.readouterr().err
    assert G.main(["sweep=nope"]) == 2
    assert "unknown sweep 'nope'" in capsys.readouterr().err
    assert G.main([str(tmp_path), "eval.ladder=[0]"]) == 2
    assert G.main([str(tmp_path / "missing")]) == 2
    assert G.main([str(tmp_path), "--", "scene=x"]) == 2
    cmd, d = W.sweep_command("rrf_network", ["scene=cornell_glossy"])
    assert d == Path("runs/sweeps/rrf_network") and "+sweep=rrf_network" in cmd and "scene=cornell_glossy" in cmd
    assert W.sweep_command("bframes_small", [])[0][2] == "experiments.bench_reproject"


def test_multirun_of_interpolate_gathered(tmp_path):
    """A real Hydra multirun (n = 2, 3; two search iterations) writes one record per job; gather reads them."""
    from frames.exr import write_frame
    from reproject.synthetic import LayeredScene

    sc = LayeredScene(height=12, width=16, bg_shift=(1.0, 0.5))
    prev, nxt = sc.frames()
    for path, fb, key in ((tmp_path / "a.exr", prev, "fwd"), (tmp_path / "b.exr", nxt, "bwd")):
        ch = {c: fb.rgb[..., i] for i, c in enumerate("RGB")}
        ch["Z"] = fb.depth
        ch.update({f"{key}.{c}": getattr(fb, key)[..., i] for i, c in enumerate("XYZ")})
        write_frame(path, ch)
    sweep_dir = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "experiments.interpolate", "-m", f"prev={tmp_path / 'a.exr'}", f"next={tmp_path / 'b.exr'}",
           "n=2,3", "reproject.iterations=1,3", "out_dir=${hydra:runtime.output_dir}", f"hydra.sweep.dir={sweep_dir}",
           "hydra.sweep.subdir=${hydra.job.num}", "hydra.output_subdir=.hydra"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-2000:]
    res = G.run([str(sweep_dir), "figures=none"], log=lambda m: None)
    rows = R.read_table(res["table"])
    assert len(rows) == 2 * (1 + 2) and {r["kind"] for r in rows} == {"interpolate"}
    assert {(r["n"], r["reproject.iterations"]) for r in rows} == {(2, 1), (2, 3), (3, 1), (3, 3)}
    assert all(r["overrides"] and "n=" in r["overrides"] for r in rows)


@pytest.mark.slow
def test_one_command_rrf_sweep_end_to_end(tmp_path):
    """gather sweep=rrf_small with a 2-point grid: trains, evaluates frames and the path tracer, table + figures."""
    d = tmp_path / "s"
    cmd = [sys.executable, "-m", "experiments.gather", "sweep=rrf_small", "eval.width=24", "eval.height=24",
           "eval.spp=64", "eval.ladder=[1,4]", "eval.repeats=1", "--", f"hydra.sweep.dir={d}",
           "hydra.sweeper.params={model.hidden:'[6,3],[10,5]'}", "train.iterations=20", "partition.max_leaves=2"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = R.read_table(d / "results.csv")
    tr = R.select(rows, kind="train")
    assert len(tr) == 2 and all(math.isfinite(r["frame_ms"]) and math.isfinite(r["flip"]) for r in tr)
    assert len(R.select(rows, kind="path_tracer")) == 2
    assert (d / "figures" / "trade_cornell_box.png").is_file()
