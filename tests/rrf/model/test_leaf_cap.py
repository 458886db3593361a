"""The adaptive fit's limits: the derived memory cap and depth, explicit overrides, the time budget,
the run record (fit_report.limits, why the fit stopped) and starving leaves; membership found within
the parent's sample set equals the brute-force box test."""
import time

import numpy as np
import pytest

from rrf.model import ensemble, mlp, partition
from rrf.model.ensemble import leaf_cap, leaf_samples

ATT = (("position", 3), ("normal", 3))
KW = dict(hidden=(4,), optimizer="adam", adam_steps=5, min_samples=60, bounds=([0] * 3, [1] * 3), progress=False,
          return_report=True)


def _data(n, seed):
    rng = np.random.default_rng(seed)
    X = rng.uniform(0, 1, (n, 6)).astype(np.float32)
    return X, (0.5 + 0.4 * np.sin(9 * X[:, :3])).astype(np.float32)


def test_bytes_per_leaf_counts_samples_activations_and_parameters():
    b = leaf_cap.bytes_per_leaf(6, (20, 10), 4096, 100.0)
    assert b["samples"] == 3 * 4096 * (6 + 3 + 3) * 4
    assert b["activations"] == 3 * 4096 * (20 + 10 + 3) * 4
    assert b["parameters"] == 16 * mlp.num_params(6, (20, 10)) + 4 * (12 + 4)
    assert b["member_indices"] == 800 and b["total"] == sum(v for k, v in b.items() if k != "total")


def test_derived_cap_is_half_the_memory_over_the_bytes_per_leaf():
    cfg = ensemble.FitConfig(max_leaves=None, max_depth=None)
    mem = (8 * 2 ** 30, "test")
    lim = leaf_cap.leaf_limits(cfg, 9, (20, 10), 100_000, 4096, 1.728, memory=mem)
    per = leaf_cap.bytes_per_leaf(9, (20, 10), 4096, 0)["total"]
    expect = int((0.5 * 8 * 2 ** 30 - 8 * 100_000 * 1.728) // per)
    assert lim["max_leaves"] == {"value": expect, "source": "derived", "rule": "memory", "memory": lim["max_leaves"]["memory"]}
    assert lim["max_leaves"]["memory"]["available_bytes"] == 8 * 2 ** 30 and lim["max_leaves"]["memory"]["source"] == "test"
    assert lim["max_depth"]["value"] == leaf_cap.DERIVED_MAX_DEPTH and lim["max_depth"]["source"] == "derived"
    assert 1000 < expect < 3000  # ~1.9 MB a leaf at 4096 samples: thousands of leaves in 4 GiB
    explicit = leaf_cap.leaf_limits(ensemble.FitConfig(max_leaves=7, max_depth=3), 9, (20, 10), 100_000, 4096, 1.7, memory=mem)
    assert explicit["max_leaves"]["value"] == 7 and explicit["max_leaves"]["source"] == "explicit"
    assert explicit["max_depth"] == {"value": 3, "source": "explicit"}
    tiny = leaf_cap.leaf_limits(cfg, 9, (20, 10), 100_000, 4096, 1.7, memory=(1000, "test"))
    assert tiny["max_leaves"]["value"] == leaf_cap.MIN_CAP


def test_available_memory_is_positive():
    avail, source = leaf_cap.available_memory_bytes()
    assert avail > 2 ** 20 and source


def test_time_admits():
    assert leaf_cap.time_admits(None, 1e9, 1.0, 10) == 10
    assert leaf_cap.time_admits(100.0, 90.0, 2.0, 10) == 5
    assert leaf_cap.time_admits(100.0, 120.0, 2.0, 10) == 0
    assert leaf_cap.time_admits(100.0, 0.0, 0.0, 10) == 10  # nothing measured yet


def test_fit_records_derived_limits_and_why_it_stopped():
    X, Y = _data(400, 0)
    Xv, Yv = _data(300, 1)
    m, rep = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, error_threshold=1e-6, max_leaves=None, max_depth=None, **KW)
    lim = rep["limits"]
    assert lim["max_leaves"]["source"] == "derived" and lim["max_leaves"]["value"] > m.num_leaves
    assert lim["max_depth"] == {"value": leaf_cap.DERIVED_MAX_DEPTH, "source": "derived",
                                "rule": "safety bound beyond any budgeted tree"}
    # nothing meets 1e-6: every leaf ends on min_samples, which starves them
    assert rep["leaves_stopped_by"]["min_samples"] == m.num_leaves == rep["starving"]["count"]
    assert lim["limited_by"] == {"min_samples": m.num_leaves}
    assert lim["stopped_because"] == f"{m.num_leaves} leaves above target stopped by min_samples"
    assert lim["time"]["per_leaf_round_s"] > 0 and lim["time"]["budget_s"] is None
    # each starving leaf's sample count is what its grown box holds (brute force)
    lo, hi = m.tree.leaf_boxes()
    pad = 1e-6 + 1e-12
    for l, n in zip(rep["starving"]["leaf_ids"], rep["starving"]["train_samples"]):
        elo, ehi = partition.expand_boxes(lo[l], hi[l], 0.1, pad)
        assert n == int(partition.in_box(X[:, :3], elo, ehi).sum())
    assert all(0 <= c < 60 for c in rep["starving"]["child_samples"])
    _, rep2 = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, error_threshold=1e-6, max_leaves=4, **KW)
    assert rep2["limits"]["max_leaves"]["source"] == "explicit"
    assert "max_leaves 4 (explicit)" in rep2["limits"]["stopped_because"]
    _, met = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, error_threshold=10.0, **KW)
    assert met["limits"]["stopped_because"] == "every leaf met the error threshold or its noise floor"
    assert met["starving"]["count"] == 0 and "time_budget" not in met["leaves_stopped_by"]


def test_time_budget_stops_the_leaves_left():
    X, Y = _data(1000, 0)
    Xv, Yv = _data(300, 1)
    m, rep = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, error_threshold=1e-6, max_leaves=None, time_budget_s=1e-3, **KW)
    assert m.num_leaves == 1 and rep["leaves_stopped_by"]["time_budget"] == 1
    assert rep["limits"]["stopped_because"] == "1 leaves above target stopped by time_budget"
    assert ensemble.FitConfig(time_budget_s=5.0).fit_key()["time_budget_s"] == 5.0
    assert "time_budget_s" not in ensemble.FitConfig().fit_key()


def test_members_within_the_parent_equal_the_box_test():
    rng = np.random.default_rng(3)
    pos = rng.uniform(-1, 2, (4000, 3)).astype(np.float32)
    tree = partition.root_tree([-1] * 3, [2] * 3)
    for _ in range(4):
        tree, _ = partition.split_leaves(tree, rng.permutation(tree.num_leaves)[: max(1, tree.num_leaves // 2 + 1)])
    sets = leaf_samples.tree_members(tree, pos, 0.1, 1e-6)
    lo, hi = tree.leaf_boxes()
    for l in range(tree.num_leaves):
        elo, ehi = partition.expand_boxes(lo[l], hi[l], 0.1, 1e-6)
        np.testing.assert_array_equal(sets[l], np.flatnonzero(partition.in_box(pos, elo, ehi)))


def test_starving_views_name_the_views_with_samples_there():
    from rrf.realtime.training import starving_views

    X, Y = _data(2000, 4)
    m, rep = ensemble.fit_rrf(X, Y, None, None, ATT, error_threshold=1e-6, max_leaves=2, **{**KW, "min_samples": 10 ** 6})
    view = (np.arange(len(X)) % 5) * (X[:, 0] > 0.5)  # views 1..4 only where x > 0.5
    out = starving_views(m, rep["starving"], X, view, top=8)
    assert out["count"] == 1 and out["feeding_views"][0]["leaf"] == 0
    assert out["views"] == [0, 1, 2, 3, 4] and sum(out["feeding_views"][0]["samples"]) == len(X)


@pytest.mark.slow
def test_thousand_leaves_train_in_flat_time_per_leaf():
    """A fit to 1,024 tiny leaves (every round splits every leaf): the warm round that trains 1,024
    leaves costs per leaf within 3x of the round that trains 128 (loose: a shared 2-core machine)."""
    from bench.scaling_leaves import fit_to_leaves
    from omegaconf import OmegaConf

    sc = OmegaConf.create({"leaf_samples": 32, "leaf_steps": 5, "hidden": [8, 4]})
    fit_to_leaves(1024, sc)  # compiles
    t0 = time.perf_counter()
    rep = fit_to_leaves(1024, sc)
    assert time.perf_counter() - t0 < 120
    per = {r["trained"]: r["round_s"] / r["trained"] for r in rep["rounds"]}
    assert rep["num_leaves"] == 1024 and per[1024] < 3.0 * per[128], per


def _train_cfg(overrides):
    from hydra import compose, initialize_config_dir

    from experiments.common import CONFIG_DIR
    from experiments.config import register

    register()  # the command schemas in Hydra's config store

    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base=None):
        return compose(config_name="train_rrf", overrides=overrides)


def test_train_rrf_limits_are_derived_by_default_and_explicit_at_the_fixed_budget():
    from rrf.realtime.training import fit_options

    cfg = fit_options(_train_cfg([]))
    assert (cfg.max_leaves, cfg.max_depth, cfg.time_budget_s) == (None, None, 3600.0)  # docs/results/training.md
    assert (cfg.split_rule, cfg.min_samples) == ("samples", 1024)
    fixed = fit_options(_train_cfg(["preset=fixed"]))
    assert (fixed.max_leaves, fixed.max_depth, fixed.split_rule, fixed.min_samples) == (64, 6, "box", 256)
    cfg = fit_options(_train_cfg(["partition.max_leaves=8", "partition.max_depth=3", "partition.time_budget_s=null"]))
    assert (cfg.max_leaves, cfg.max_depth, cfg.time_budget_s) == (8, 3, None)
    debug = fit_options(_train_cfg(["preset=debug"]))
    assert (debug.max_leaves, debug.max_depth) == (4, 2)  # the golden metrics' caps
    for bad, msg in (("partition.max_leaves=0", "partition.max_leaves must be an integer >= 1 or null"),
                     ("partition.max_depth=-1", "partition.max_depth must be an integer >= 0 or null"),
                     ("partition.time_budget_s=0", "partition.time_budget_s must be > 0 seconds or null")):
        with pytest.raises(ValueError, match=msg):
            fit_options(_train_cfg([bad]))


def test_stop_summary_names_the_cap_and_its_source():
    from rrf.realtime.training import stop_summary

    m = {"leaves_stopped_by": {"error_threshold": 1, "noise": 0, "max_depth": 0, "max_leaves": 3, "min_samples": 0},
         "fit_report": {"limits": {"max_leaves": {"value": 4, "source": "explicit"}, "max_depth": {"value": 32, "source": "derived"}}}}
    assert stop_summary(m) == ("leaves: 1 met the error threshold, 3 stopped at partition.max_leaves 4 (explicit) "
                               "(3 still above both: a tree limit, not the error, ended the fit there)")
