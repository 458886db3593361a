"""Reproducibility, golden metrics and interrupted runs of ``python -m experiments.train_rrf``
(issue 6.3 and 6.4), all through the command line in subprocesses.

- Two runs of the same command and seed in separate cache and run folders make bit-identical
  dataset shards (every array but the shard's generation time), model parameters and metrics
  (every key but timings and the paths of the two folders); by default through the interrupted
  run below, with ``-m slow`` also for two uninterrupted runs.
- A run killed with SIGKILL during data generation, started again and killed during training,
  then started a third time, keeps every shard the earlier processes finished (same mtime, never
  rewritten), resumes from the last round checkpoint (``train_state.npz``) and ends with the
  same parameters, bit for bit, and the same metrics as the uninterrupted run. Round boundaries
  resume bitwise because the state holds the exact float32 model of the round and everything the
  next round needs is recomputed deterministically from it and the (identical) data.
- Golden debug-preset metrics of each built-in scene (cornell_box by default, the others with
  ``-m slow``).

``data.views_per_shard=1`` makes one shard per view so a kill lands between shards; it does not
change the data (each view's samples are seeded by the view index), so the runs here are the
debug preset's runs.
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ARGS = ["preset=debug", "data.views_per_shard=1"]
# Keys that measure the run's machine, not its result: timings, and the free memory a derived leaf cap
# reads (recorded under fit_report.limits whether the cap was derived or explicit).
TIMING_KEYS = {"datagen_s", "datagen_wall_s", "train_s", "total_s", "eval_s", "data_s", "samples_per_s",
               "per_leaf_round_s", "elapsed_s", "split_s", "prepare_s", "round_s", "memory"}
# Keys a resumed run reports differently by design: whether it resumed, and its fit report, whose
# per-round history covers only the rounds the last process ran (the earlier ones live in the
# killed process's train_state.npz, which is removed at the end).
RESUME_KEYS = {"resumed", "fit_report"}
# one shard per view: 12 train + 2 val + 2 test views, and the val views' second traces (the noise
# estimate of partition.noise_factor, val_noise_<k>.npz)
NUM_SHARDS = 12 + 2 + 2 + 2


def _cmd(root: Path, tag: str, *extra) -> list[str]:
    return [sys.executable, "-m", "experiments.train_rrf", *ARGS, f"data.cache_dir={root / ('cache_' + tag)}",
            f"hydra.run.dir={root / ('run_' + tag)}", *extra]


def _shards(root: Path, tag: str) -> dict[str, int]:
    """Finished shard files (name -> mtime in ns) of a run's cache (temporary files start with '.')."""
    out = {}
    for p in (root / f"cache_{tag}").glob("*/*.npz"):
        if not p.name.startswith("."):
            out[p.name] = p.stat().st_mtime_ns
    return out


def _start_and_kill(root: Path, tag: str, ready, timeout: float = 300.0) -> float:
    """Start the run, poll every 5 ms until ``ready()`` is true, then SIGKILL it; returns seconds."""
    p = subprocess.Popen(_cmd(root, tag), cwd=root, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    try:
        while p.poll() is None:
            if ready():
                p.send_signal(signal.SIGKILL)
                p.wait()
                return time.monotonic() - t0
            if time.monotonic() - t0 > timeout:
                raise AssertionError(f"{tag}: nothing to kill on within {timeout} s")
            time.sleep(0.005)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    raise AssertionError(f"{tag}: the run finished (rc {p.returncode}) before it could be killed: {p.stderr.read()[-2000:]}")


def _strip(obj, drop=TIMING_KEYS):
    if isinstance(obj, dict):
        return {k: _strip(v, drop) for k, v in obj.items() if k not in drop}
    if isinstance(obj, list):
        return [_strip(v, drop) for v in obj]
    return obj


def _metrics(root: Path, tag: str) -> dict:
    m = json.loads((root / f"run_{tag}" / "metrics.json").read_text())
    m["config"]["data"].pop("cache_dir")  # the one config value the runs differ in
    return m


def _arrays(path: Path) -> dict:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A: the uninterrupted command. C: the same command in other folders, killed once during data
    generation and once during training, then run to the end (while A runs). Returns the root
    folder and what C's kills left behind."""
    root = tmp_path_factory.mktemp("runs")
    procs = {t: subprocess.Popen(_cmd(root, t), cwd=root, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for t in ("A",)}
    info = {}
    # kill 1: as soon as one shard is complete; the data of the other views is not made yet
    info["kill1_s"] = _start_and_kill(root, "C", lambda: len(_shards(root, "C")) >= 1)
    info["after_kill1"] = _shards(root, "C")
    info["run_dir_after_kill1"] = sorted(p.name for p in (root / "run_C").iterdir())
    time.sleep(0.05)  # mtime resolution: a rewrite now would show
    # kill 2: as soon as the first partition round is checkpointed
    state = root / "run_C" / "train_state.npz"
    info["kill2_s"] = _start_and_kill(root, "C", state.exists)
    info["after_kill2"] = _shards(root, "C")
    info["run_dir_after_kill2"] = sorted(p.name for p in (root / "run_C").iterdir() if not p.name.endswith(".tmp"))
    from rrf.model import checkpoint

    info["state_round"] = checkpoint.load_checkpoint(state).meta["extra"]["round"]["round"]
    time.sleep(0.05)
    final = subprocess.run(_cmd(root, "C"), cwd=root, capture_output=True, text=True, timeout=600)
    assert final.returncode == 0, final.stderr[-3000:]
    for t, p in procs.items():
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, (t, err[-3000:])
    info["final"] = _shards(root, "C")
    return root, info


@pytest.fixture(scope="module")
def run_b(runs):
    """B: the uninterrupted command once more, in its own folders."""
    root, _ = runs
    p = subprocess.run(_cmd(root, "B"), cwd=root, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return root


@pytest.mark.slow  # the default run checks the same through the interrupted run C (test below)
def test_same_config_and_seed_give_bit_identical_data_parameters_and_metrics(run_b):
    root = run_b
    a, b = _shards(root, "A"), _shards(root, "B")
    assert sorted(a) == sorted(b) and len(a) == NUM_SHARDS
    (ka,), (kb,) = (list((root / f"cache_{t}").iterdir()) for t in "AB")
    assert ka.name == kb.name  # same dataset key
    for name in a:
        sa, sb = _arrays(ka / name), _arrays(kb / name)
        assert sa.keys() == sb.keys()
        for k in sa:
            if k != "seconds":  # the shard's generation time
                np.testing.assert_array_equal(sa[k], sb[k], err_msg=f"{name}:{k}")
    ma, mb = (_arrays(root / f"run_{t}" / "model.npz") for t in "AB")
    assert ma.keys() == mb.keys()
    for k in ma:
        np.testing.assert_array_equal(ma[k], mb[k], err_msg=k)  # parameters, tree, normalisation, metadata
    assert _strip(_metrics(root, "A")) == _strip(_metrics(root, "B"))


def test_every_run_records_seed_versions_backend_and_resolved_config(runs, mi):
    root, _ = runs
    m = json.loads((root / "run_A" / "metrics.json").read_text())
    assert m["seed"] == 0 and m["backend"] == mi.variant() and m["jax_backend"] == "cpu"
    import jax

    assert m["versions"]["jax"] == jax.__version__ and m["versions"]["mitsuba"] == mi.__version__
    assert all(m["versions"][p] for p in ("python", "jaxlib", "numpy", "drjit", "hydra-core"))
    c = m["config"]  # resolved: the preset's values and the overrides are in it
    assert c["seed"] == 0 and c["data"]["width"] == 24 and c["data"]["views_per_shard"] == 1
    assert c["data"]["cache_dir"] == str(root / "cache_A") and c["model"]["hidden"] == [8, 4]
    assert (root / "run_A" / "config.yaml").is_file() and (root / "run_A" / ".hydra" / "overrides.yaml").is_file()


def test_killed_runs_resume_from_shards_and_checkpoint_and_end_identical(runs):
    root, info = runs
    print(f"\nkill 1 after {info['kill1_s']:.1f} s with shards {sorted(info['after_kill1'])}; "
          f"kill 2 after {info['kill2_s']:.1f} s at round {info['state_round']}")
    # kill 1 left some but not all shards, and no model, metrics or train state
    assert 1 <= len(info["after_kill1"]) < NUM_SHARDS
    assert info["run_dir_after_kill1"] == [".hydra"]
    # kill 2: the shards of kill 1 were reused (never rewritten), the rest made, a round checkpointed
    assert all(info["after_kill2"][n] == t for n, t in info["after_kill1"].items())
    assert len(info["after_kill2"]) == NUM_SHARDS
    assert info["run_dir_after_kill2"] == [".hydra", "train_state.npz"]
    # the final run rewrote no shard and resumed from the checkpoint
    assert info["final"] == info["after_kill2"]
    assert sorted(p.name for p in (root / "run_C").iterdir()) == [".hydra", "config.yaml", "metrics.json", "model.npz"]
    mc, ma = _metrics(root, "C"), _metrics(root, "A")
    assert mc["resumed"] is True and ma["resumed"] is False
    drop = TIMING_KEYS | RESUME_KEYS
    assert _strip(mc, drop) == _strip(ma, drop)
    for k in ("val_rel_l2", "val_rel_mse", "train_rel_l2", "num_leaves", "passed"):
        assert mc["fit_report"][k] == ma["fit_report"][k], k
    pa, pc = (_arrays(root / f"run_{t}" / "model.npz") for t in "AC")
    for k in pa:
        if k != "__meta__":
            np.testing.assert_array_equal(pc[k], pa[k], err_msg=k)
    # the data are the uninterrupted run's too
    (kc,), (ka,) = (list((root / f"cache_{t}").iterdir()) for t in "CA")
    for name in info["final"]:
        sc, sa = _arrays(kc / name), _arrays(ka / name)
        for k in sa:
            if k != "seconds":
                np.testing.assert_array_equal(sc[k], sa[k], err_msg=f"{name}:{k}")


# ----------------------------------------------------------------------------------- golden
# Debug-preset metrics (``python -m experiments.train_rrf preset=debug scene=NAME``) computed once
# (last with the per-channel relative loss, train.relative_channels) with the code of this commit on llvm_ad_rgb + JAX CPU (Adam, 20 steps per round). Structure and
# sample counts must match exactly. relMSE values get rtol 2 %: the same machine reproduces them
# bit for bit (test above); the tolerance only absorbs float reassociation between CPUs and
# library builds (vector widths in Dr.Jit/XLA), which moves them by ~1e-5, while a real change
# moves them far more (seed=1 instead of 0 moves cornell_box's val relMSE by 40 %). A deliberate
# change of the debug preset, the data or the training defaults must update these numbers:
# rerun the command and copy the keys below from its metrics.json.
GOLDEN = {
    "cornell_box": dict(attributes=["position", "light", "to_light", "normal", "diffuse"], num_partitions=4,
                        num_params=748, model_bytes=3920, samples={"train": 6414, "val": 1097, "test": 1102},
                        val_relmse_indirect=0.13877374934873532, test_relmse_indirect=0.09297174075959061),
    "cornell_glossy": dict(attributes=["position", "view", "light", "to_light", "normal", "diffuse", "specular",
                                       "roughness"],
                           num_partitions=4, num_params=972, model_bytes=5040,
                           samples={"train": 6414, "val": 1097, "test": 1102},
                           val_relmse_indirect=0.2306975816741959, test_relmse_indirect=0.16870350086093755),
    "textured_room": dict(attributes=["position", "view", "light", "to_light", "normal", "diffuse", "specular",
                                      "roughness"],
                          num_partitions=4, num_params=972, model_bytes=5040,
                          samples={"train": 6142, "val": 1066, "test": 1038},
                          val_relmse_indirect=0.09962592128203841, test_relmse_indirect=0.07911685339359394),
}
RTOL = 0.02


def _check_golden(m: dict, scene: str, mi) -> None:
    if mi.variant() != "llvm_ad_rgb":
        pytest.skip(f"golden metrics are for llvm_ad_rgb; {mi.variant()} draws other random numbers")
    g = GOLDEN[scene]
    for k, v in g.items():
        if k.endswith("relmse_indirect"):
            assert m[k] == pytest.approx(v, rel=RTOL), (scene, k, m[k])
        else:
            assert m[k] == v, (scene, k, m[k])


def test_golden_debug_metrics_cornell_box(runs, mi):
    root, _ = runs
    _check_golden(json.loads((root / "run_A" / "metrics.json").read_text()), "cornell_box", mi)


@pytest.fixture(scope="module")
def golden_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("golden")
    procs = {s: subprocess.Popen([sys.executable, "-m", "experiments.train_rrf", "preset=debug", f"scene={s}",
                                  f"data.cache_dir={root / 'cache'}", f"hydra.run.dir={root / s}"],
                                 cwd=root, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for s in ("cornell_glossy", "textured_room")}
    for s, p in procs.items():
        _, err = p.communicate(timeout=900)
        assert p.returncode == 0, (s, err[-3000:])
    return root


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["cornell_glossy", "textured_room"])
def test_golden_debug_metrics_other_scenes(golden_runs, scene, mi):
    _check_golden(json.loads((golden_runs / scene / "metrics.json").read_text()), scene, mi)


def test_different_seeds_draw_different_views(scenes):
    """The seed reaches the data: another seed, other lights and cameras (same seed, same ones)."""
    from rrf.scene.training_data import sample_views

    sc = scenes("cornell_box")
    a, b, c = (sample_views(sc, "train", 3, 2, 8, 8, s) for s in (0, 0, 1))
    assert all(np.array_equal(u.light, v.light) and np.array_equal(u.camera.origin, v.camera.origin) for u, v in zip(a, b))
    assert not any(np.array_equal(u.light, v.light) for u, v in zip(a, c))
