"""Scale-out through hydra-submitit-launcher (the ``cluster`` extra, installed by scripts/setup.sh): the
SLURM launcher config (``hydra/launcher=slurm``) is that plugin's, and a two-point sweep runs through
the same plugin's ``submitit_local`` launcher, the path a cluster run takes minus the scheduler."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

import experiments.config  # noqa: F401  (registers the schemas)
from experiments.common import CONFIG_DIR, compose_jobs


def _launcher(overrides):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base=None):
        return compose(config_name="train_rrf", overrides=overrides, return_hydra_config=True).hydra.launcher


def test_slurm_and_local_submitit_are_one_plugin():
    slurm = _launcher(["+sweep=rrf_small", "hydra/launcher=slurm", "hydra.launcher.partition=gpu"])
    local = _launcher(["+sweep=rrf_small", "hydra/launcher=submitit_local"])
    plugin = "hydra_plugins.hydra_submitit_launcher.submitit_launcher."
    assert slurm._target_ == plugin + "SlurmLauncher" and local._target_ == plugin + "LocalLauncher"
    assert slurm.partition == "gpu" and slurm.gpus_per_node >= 1 and slurm.cpus_per_task == 8
    assert slurm.submitit_folder == local.submitit_folder == "runs/sweeps/rrf_small/.submitit/%j"  # the sweep's dir
    # the override check composes every job of such a sweep (12 points of rrf_small)
    assert len(compose_jobs("train_rrf", ["+sweep=rrf_small", "hydra/launcher=slurm"])) == 12


@pytest.mark.slow
def test_two_point_sweep_through_submitit_local(tmp_path):
    tiny = ["preset=debug", "data.width=16", "data.height=16", "data.spp=4", "data.train_lights=2",
            "data.train_cameras=1", "data.val_lights=1", "data.val_cameras=1", "data.test_lights=1",
            "data.test_cameras=1", "train.iterations=5", "partition.max_leaves=1", "partition.max_depth=0",
            "backend.threads=1"]
    sweep = tmp_path / "sweep"
    proc = subprocess.run(
        [sys.executable, "-m", "experiments.train_rrf", "-m", "hydra/launcher=submitit_local", "model.hidden=[4],[6]",
         f"hydra.sweep.dir={sweep}", f"data.cache_dir={tmp_path / 'cache'}", *tiny],
        cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, (proc.stdout[-2000:], proc.stderr[-3000:])
    runs = {}
    for job in ("0", "1"):
        d = sweep / job
        m = json.loads((d / "metrics.json").read_text())
        assert (d / "model.npz").is_file() and (d / "config.yaml").is_file()
        assert m["num_partitions"] == 1 and m["num_params"] > 0 and 0 <= m["val_relmse_indirect"] < 10
        runs[tuple(m["hidden"]) if "hidden" in m else job] = m
    # one network per job: [4] and [6] hidden units on the same inputs
    sizes = sorted(m["num_params"] for m in runs.values())
    assert sizes[0] < sizes[1]
    assert list((sweep / ".submitit").iterdir())  # the jobs went through submitit (its logs and pickles)
