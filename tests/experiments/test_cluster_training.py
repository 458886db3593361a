"""One scene's training over the jobs of an array (rrf.realtime.distributed, rrf.model.ensemble.subtrees,
``experiments.train_rrf_cluster``): the shares of shards and subtrees are disjoint and complete, a data
job that died is re-run without remaking a finished shard, the dataset of two jobs is the one
process's bit for bit, and the kd-subtree fit merged from its jobs equals the fit of one process."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import jax
import numpy as np
import pytest

from rrf.model import ensemble, partition
from rrf.model.ensemble import subtrees
from tests.paths import REPO


@pytest.mark.parametrize("count, jobs", [(0, 1), (1, 2), (7, 2), (8, 3), (5, 8)])
def test_shares_are_disjoint_and_complete(count, jobs):
    shares = [subtrees.job_share(count, jobs, j) for j in range(jobs)]
    flat = sorted(i for s in shares for i in s)
    assert flat == list(range(count))  # every item once
    assert max(len(s) for s in shares) - min(len(s) for s in shares) <= 1  # balanced
    for bad in ((count, jobs, jobs), (count, jobs, -1), (count, 0, 0)):
        with pytest.raises(ValueError, match="job must be in 0..jobs-1"):
            subtrees.job_share(*bad)


def _tiny_spec():
    from rrf.scene import training_data as td

    return td.DataSpec({"train": 3, "val": 2, "test": 1}, {"train": 1, "val": 1, "test": 1}, 8, 8, 4, 1, 3)


def _shards(root):
    out = {}
    for f in sorted(os.listdir(root)):
        if f.endswith(".npz") and not f.startswith("."):
            with np.load(root / f) as z:
                out[f] = {k: z[k] for k in z.files if k != "seconds"}
    return out


def test_data_jobs_make_the_one_process_dataset_and_resume(scenes, tmp_path):
    from rrf.realtime import distributed
    from rrf.scene import training_data as td

    sc, spec = scenes("cornell_box"), _tiny_spec()
    units = distributed.data_units(sc, spec)
    assert units == [("train", 0), ("train", 1), ("train", 2), ("val", 0), ("val", 1), ("test", 0)]
    one = tmp_path / "one"
    for s in td.SPLITS:  # the one-process dataset, as train_rrf makes it
        td.generate_split(sc, spec, s, one, progress=False, noise=s == "val")
    two = tmp_path / "two"
    assert len(distributed.missing_shards(sc, spec, two, noise=True)) == 8
    made = [distributed.make_data_share(sc, spec, two, j, 2, noise=True, progress=False) for j in (0, 1)]
    assert made[0]["shards"] == ["train 0", "train 2", "val 1"] and made[1]["shards"] == ["train 1", "val 0", "test 0"]
    root = two / td.dataset_key(sc, spec)
    a, b = _shards(one / td.dataset_key(sc, spec)), _shards(root)
    assert sorted(a) == sorted(b) and len(a) == 8  # 6 shards and the val shards' second estimates
    for f in a:
        assert a[f].keys() == b[f].keys() and all(np.array_equal(a[f][k], b[f][k]) for k in a[f]), f
    assert distributed.missing_shards(sc, spec, two, noise=True) == []
    # a job that died: one shard gone, another left as the temporary of an unfinished write
    (root / "train_0002.npz").unlink()
    (root / ".train_0002.npz.x.tmp.npz").write_bytes(b"half")
    kept = {f: os.stat(root / f).st_mtime_ns for f in a if f != "train_0002.npz"}
    assert distributed.missing_shards(sc, spec, two, noise=True) == ["train 2"]
    again = distributed.make_data_share(sc, spec, two, 0, 2, noise=True, progress=False)
    assert again["made"] == ["train 2"]  # only the missing shard is traced again
    assert {f: os.stat(root / f).st_mtime_ns for f in kept} == kept  # the finished ones untouched
    b = _shards(root)
    assert all(np.array_equal(a["train_0002.npz"][k], b["train_0002.npz"][k]) for k in a["train_0002.npz"])
    full = td.generate_split(sc, spec, "train", two, progress=False)
    assert full.fresh_seconds == 0.0 and full.size == sum(len(a[f"train_{k:04d}.npz"]["target"]) for k in range(3))


def _data(n, seed):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    nrm = np.tile(np.array([[0, 1, 0]], np.float32), (n, 1))
    y = (np.where(pos[:, :1] > 0, 1.0 + 0.3 * np.sin(3 * pos[:, 1:2]), 0.5 - 0.1 * pos[:, 1:2])
         + 0.2 * np.cos(4 * pos[:, 2:3]))
    return np.concatenate([pos, nrm], 1), np.concatenate([y, 0.8 * y, 0.5 * y], 1).astype(np.float32)


ATT = (("position", 3), ("normal", 3))
CFG = ensemble.FitConfig(hidden=(6,), optimizer="adam", error_threshold=0.02, adam_steps=120, min_samples=40,
                         max_samples_per_leaf=0, max_depth=4, max_leaves=64, relative_floor=0.3,
                         relative_channels=True)


def _boxes(m):
    lo, hi = m.tree.leaf_boxes()
    return sorted(map(tuple, np.c_[lo, hi].tolist()))


def _leaves(m):
    return jax.tree_util.tree_leaves(m.to_numpy())


@pytest.fixture(scope="module")
def split_case():
    X, Y = _data(2500, 0)
    Xv, Yv = _data(700, 1)
    ref, rep = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, CFG, progress=False, return_report=True)
    return (X, Y, Xv, Yv), ref, rep


def test_subtree_fit_merged_from_jobs_equals_one_process(split_case):
    (X, Y, Xv, Yv), ref, rep = split_case
    Xt, _ = _data(900, 2)
    # depth 0: one subtree is the whole fit, bit for bit
    whole, _ = subtrees.fit_split(X, Y, Xv, Yv, ATT, CFG, 0)
    assert all(np.array_equal(a, b) for a, b in zip(_leaves(whole), _leaves(ref)))
    top = subtrees.fit_top(X, Y, Xv, Yv, ATT, CFG, 1)
    assert len(top["frontier"]) == 2 and top["tree"].num_leaves == 2
    # two jobs, each its share of the subtrees, merged in either order: one model, however many jobs
    subs = [subtrees.fit_subtree(X, Y, Xv, Yv, top, k, CFG) for k in (1, 0)]
    merged, mrep = subtrees.merge_subtrees(top, subs, CFG, Xv, Yv)
    one, _ = subtrees.fit_split(X, Y, Xv, Yv, ATT, CFG, 1, jobs=1)
    assert all(np.array_equal(a, b) for a, b in zip(_leaves(merged), _leaves(one)))
    # against fit_rrf in one process: the same tree, the networks up to float32 rounding
    assert merged.num_leaves == ref.num_leaves > 4 and _boxes(merged) == _boxes(ref)
    lookup = np.asarray(partition.lookup(merged.tree, Xt[:, :3]))
    assert np.array_equal(lookup, partition.lookup_bruteforce(merged.tree, Xt[:, :3]))  # a valid merged tree
    a, b = np.asarray(ensemble.predict_grouped(merged, Xt)), np.asarray(ensemble.predict_grouped(ref, Xt))
    assert np.max(np.abs(a - b) / (np.abs(b) + 1e-3)) < 1e-4
    assert mrep["leaves_stopped_by"] == rep["leaves_stopped_by"] and mrep["num_leaves"] == ref.num_leaves
    np.testing.assert_allclose(np.sort(mrep["leaf"]["err"]), np.sort(rep["leaf"]["err"]), rtol=1e-3)
    assert mrep["val_rel_l2"] == pytest.approx(rep["val_rel_l2"], rel=1e-4)


def test_derived_caps_reach_the_subtrees_as_derived(split_case):
    """partition.max_leaves/max_depth null: no share of a cap to split, each job derives its own."""
    import dataclasses

    (X, Y, Xv, Yv), _, _ = split_case
    cfg = dataclasses.replace(CFG, max_leaves=None, max_depth=None)
    top = subtrees.fit_top(X, Y, Xv, Yv, ATT, cfg, 1)
    assert subtrees.subtree_budget(top, cfg) is None
    merged, _ = subtrees.merge_subtrees(top, [subtrees.fit_subtree(X, Y, Xv, Yv, top, k, cfg) for k in (0, 1)], cfg, Xv, Yv)
    lookup = np.asarray(partition.lookup(merged.tree, X[:200, :3]))
    assert merged.num_leaves >= 2 and np.array_equal(lookup, partition.lookup_bruteforce(merged.tree, X[:200, :3]))


def test_subtree_budgets_keep_the_leaf_cap_and_merge_needs_every_subtree(split_case):
    (X, Y, Xv, Yv), _, _ = split_case
    import dataclasses

    cfg = dataclasses.replace(CFG, max_leaves=7)
    top = subtrees.fit_top(X, Y, Xv, Yv, ATT, cfg, 2)
    assert subtrees.subtree_budget(top, cfg) == 1 + (7 - top["tree"].num_leaves) // len(top["frontier"])
    subs = [subtrees.fit_subtree(X, Y, Xv, Yv, top, k, cfg) for k in range(len(top["frontier"]))]
    model, _ = subtrees.merge_subtrees(top, subs, cfg)
    assert model.num_leaves <= 7
    with pytest.raises(ValueError, match="merge needs subtrees"):
        subtrees.merge_subtrees(top, subs[1:], cfg)
    with pytest.raises(ValueError, match="one network size"):
        subtrees.fit_top(X, Y, Xv, Yv, ATT, dataclasses.replace(cfg, hidden=((4,), (6,))), 1)


def _cluster(args, cwd, timeout=900):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "experiments.train_rrf_cluster", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("args, words", [
    (["cluster.stage=fit"], "cluster.stage must be one of"),
    (["cluster.job=2", "cluster.jobs=2"], "job must be in 0..jobs-1"),
    (["cluster.stage=merge", "preset=debug", "data.spp=3"], "data shard(s) missing"),
    (["model.grow=[[30,10]]", "preset=debug", "data.spp=3"], "one network size"),
    (["partition.grow_data=true", "partition.holdout_share=0.125", "preset=debug", "data.spp=3"], "train_rrf_cluster does not run this"),
    (["partition.starving_views=2", "preset=debug", "data.spp=3"], "partition.starving_views=2"),
])
def test_bad_stage_input_is_one_line(tmp_path, args, words):
    proc = _cluster([f"cluster.run_dir={tmp_path / 'run'}", f"data.cache_dir={tmp_path / 'cache'}",
                     "backend.threads=1", *args], tmp_path, timeout=300)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("error: ") and words in lines[-1], lines[-3:]
    assert not (tmp_path / "run").exists()  # no partial output


def test_a_lost_subtree_is_refitted_alone_and_merges_to_the_same_model(scenes, tmp_path):
    from experiments.common import compose_jobs
    from rrf.realtime import distributed

    (cfg,) = compose_jobs("train_rrf_cluster", [
        "preset=debug", "data.width=12", "data.height=12", "data.spp=4", "data.views_per_shard=3",
        "train.iterations=10", "partition.noise_factor=0", "cluster.top_depth=1", "progress=false", f"data.cache_dir={tmp_path / 'cache'}"])
    run = tmp_path / "run"
    sc = scenes("cornell_box")
    first = distributed.run_stage(sc, cfg, run)["metrics"]
    model = _model(run)
    assert first["cluster"]["subtrees"] == 2
    distributed.subtree_path(run, 1).unlink()
    kept = os.stat(distributed.subtree_path(run, 0)).st_mtime_ns
    cfg.cluster.stage = "merge"
    with pytest.raises(ValueError, match=r"1 of 2 subtree\(s\) missing \(1\)"):
        distributed.run_stage(sc, cfg, run)
    cfg.cluster.stage, cfg.cluster.jobs = "subtrees", 2
    for job in (0, 1):
        cfg.cluster.job = job
        assert distributed.run_stage(sc, cfg, run)["subtrees"] == [job]
    assert os.stat(distributed.subtree_path(run, 0)).st_mtime_ns == kept  # the finished subtree untouched
    cfg.cluster.stage = "merge"
    distributed.run_stage(sc, cfg, run)
    again = _model(run)
    assert again.keys() == model.keys() and all(np.array_equal(again[k], model[k]) for k in model)


TINY = ["preset=debug", "data.views_per_shard=2", "backend.threads=1", "cluster.top_depth=1", "progress=false",
        "train.max_samples_per_leaf=0"]


def _model(run):
    with np.load(run / "model.npz") as z:
        return {k: z[k] for k in z.files if not k.startswith("meta")}


@pytest.mark.slow
def test_two_submitit_local_workers_make_the_one_process_dataset_and_model(tmp_path):
    from rrf.model import checkpoint

    one, two = tmp_path / "one", tmp_path / "two"
    proc = _cluster([*TINY, f"cluster.run_dir={one}", f"data.cache_dir={tmp_path / 'cache1'}"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    common = [*TINY, f"cluster.run_dir={two}", f"data.cache_dir={tmp_path / 'cache2'}"]
    array = ["-m", "hydra/launcher=submitit_local", "cluster.jobs=2", "cluster.job=0,1"]
    for stage in ("data", "top", "subtrees", "merge"):
        proc = _cluster([*(array if stage in ("data", "subtrees") else []), f"cluster.stage={stage}", *common], tmp_path)
        assert proc.returncode == 0, (stage, proc.stderr[-3000:])
    assert list((two / "jobs" / "data" / ".submitit").iterdir()) and list((two / "jobs" / "subtrees" / ".submitit").iterdir())
    # the dataset: the same shard files, array for array
    (k1,), (k2,) = os.listdir(tmp_path / "cache1"), os.listdir(tmp_path / "cache2")
    assert k1 == k2
    a, b = _shards(tmp_path / "cache1" / k1), _shards(tmp_path / "cache2" / k2)
    assert sorted(a) == sorted(b) and len(a) > 8
    for f in a:
        assert all(np.array_equal(a[f][k], b[f][k]) for k in a[f]), f
    # the model: bit for bit the one process's
    ma, mb = _model(one), _model(two)
    assert ma.keys() == mb.keys() and all(np.array_equal(ma[k], mb[k]) for k in ma)
    m = json.loads((two / "metrics.json").read_text())
    assert m["cluster"]["subtrees"] == 2 and sorted(s["job"] for s in m["cluster"]["subtree"]) == [0, 1]
    assert m["num_partitions"] >= 2 and (two / "config.yaml").is_file()
    # and train_rrf's plain fit on the same data: the same tree, networks up to float32 rounding
    ref = tmp_path / "ref"
    plain_args = [t for t in TINY if not t.startswith("cluster.")]
    proc = subprocess.run([sys.executable, "-m", "experiments.train_rrf", *plain_args, f"hydra.run.dir={ref}",
                           f"data.cache_dir={tmp_path / 'cache1'}"],
                          cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(REPO)}, capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    split, plain = (checkpoint.load_checkpoint(d / "model.npz").model for d in (two, ref))
    assert _boxes(split) == _boxes(plain)
    Xt = np.asarray(plain.in_center)  # every leaf's own centre, and points between them
    Xt = np.concatenate([Xt, 0.5 * (Xt[:1] + Xt)])
    pa, pb = (np.asarray(ensemble.predict_grouped(m_, Xt)) for m_ in (split, plain))
    assert np.max(np.abs(pa - pb) / (np.abs(pb) + 1e-3)) < 1e-3
