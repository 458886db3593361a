"""Training data that follows the tree (rrf.realtime.data_growth, partition.grow_data): on a tiny
cornell_box fit whose leaves stop at min_samples, the rounds aim views inside those leaves, the
leaves split, the record's counts are the data's, and a same-seed rerun (its views from the cache)
gives the same model."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from rrf.model import partition
from rrf.realtime import data_growth, starving
from tests.rrf.realtime.test_starving_views import STARVING, _cfg

GROW = STARVING + ["partition.split_rule=samples"]


@pytest.fixture(scope="module")
def runs(scenes, tmp_path_factory):
    """The tiny fit without growth, with it, and with it again (same seed, same data cache)."""
    from rrf.model import checkpoint
    from rrf.realtime.training import train_scene

    tmp = tmp_path_factory.mktemp("growth")
    cache = f"data.cache_dir={tmp / 'data'}"
    out = {}
    for name, extra in (("off", []), ("on", ["partition.grow_data=true"]), ("again", ["partition.grow_data=true"])):
        metrics = train_scene(scenes("cornell_box"), _cfg(GROW + [cache] + extra), tmp / name)
        out[name] = (metrics, checkpoint.load_checkpoint(tmp / name / "model.npz").model)
    return out


def test_starving_leaves_split_once_views_are_added(runs):
    (off, _), (on, _) = runs["off"], runs["on"]
    starved = off["fit_report"]["starving"]
    assert starved["count"] > 0 and off["leaves_stopped_by"]["min_samples"] == starved["count"]
    assert all(0 <= c < starved["min_samples"] for c in starved["child_samples"])  # below min_samples, not empty
    assert "data_growth" not in off["fit_report"]
    g = on["fit_report"]["data_growth"]
    first = g["rounds"][0]
    assert first["leaves"] == sorted(starved["leaf_ids"]) and first["leaves_before"] == off["num_partitions"]
    assert first["split"] > 0 and on["num_partitions"] > off["num_partitions"]
    assert on["leaves_stopped_by"].get("min_samples", 0) < off["leaves_stopped_by"]["min_samples"]
    assert g["stopped"] in ("nothing starves", "round limit", "no starving leaf can be fed", "data cap", "time budget")
    if g["stopped"] == "nothing starves":
        assert on["fit_report"]["starving"]["count"] == 0 and g["starving_after"] == 0


def test_views_are_aimed_inside_the_starving_leaves(runs, scenes):
    (_, off_model), (on, _) = runs["off"], runs["on"]
    first = on["fit_report"]["data_growth"]["rounds"][0]
    lo, hi = (np.asarray(b) for b in off_model.tree.leaf_boxes())
    ids = first["leaves"]
    alo, ahi = (np.asarray(b) for b in first["aims"])
    eps = 1e-6
    assert np.all(alo >= lo[ids] - eps) and np.all(ahi <= hi[ids] + eps)  # each aim inside its leaf's box
    scene = scenes("cornell_box")
    views = starving.aimed_views(scene, (alo, ahi), first["views_per_leaf"], 24, 24, None, seed=0)
    owner = np.repeat(np.arange(len(ids)), first["views_per_leaf"])
    targets = np.stack([v.camera.target for v in views])
    assert len(views) == first["views"]
    assert np.all(targets >= lo[ids][owner] - eps) and np.all(targets <= hi[ids][owner] + eps)
    # and the samples land there: every fed leaf's aimed child holds more training samples after
    before, after = np.array(first["samples_in_smaller_children_before"]), np.array(first["samples_in_smaller_children_after"])
    assert np.all(after > before)
    assert np.all(np.array(first["samples_in_leaves_after"]) > np.array(first["samples_in_leaves_before"]))


def test_the_record_counts_the_data(runs):
    (off, _), (on, _) = runs["off"], runs["on"]
    g = on["fit_report"]["data_growth"]
    assert g["views"] == sum(r["views"] for r in g["rounds"]) and g["samples"] == sum(r["samples"] for r in g["rounds"])
    assert all(r["views"] == sum(r["views_per_leaf"]) for r in g["rounds"])
    assert all(1 <= c <= data_growth.MAX_VIEWS_PER_LEAF for r in g["rounds"] for c in r["views_per_leaf"])
    assert on["samples"]["train"] == off["samples"]["train"] + g["samples"]
    assert on["views"]["train"] == off["views"]["train"] + g["views"] == g["base_views"] + g["views"]
    for a, b in zip(g["rounds"], g["rounds"][1:]):
        assert b["leaves_before"] == a["leaves_after"]
    assert g["rounds"][-1]["starving_after"] == g["starving_after"] == on["fit_report"]["starving"]["count"]


def test_a_same_seed_rerun_gives_the_same_model_from_the_cached_views(runs):
    (on, m1), (again, m2) = runs["on"], runs["again"]
    g1, g2 = on["fit_report"]["data_growth"], again["fit_report"]["data_growth"]
    assert all(r["from_cache"] and r["traced_s"] == 0.0 for r in g2["rounds"])  # nothing traced again
    assert [r["views_per_leaf"] for r in g1["rounds"]] == [r["views_per_leaf"] for r in g2["rounds"]]
    assert m1.num_leaves == m2.num_leaves
    assert np.array_equal(np.asarray(m1.tree.lo), np.asarray(m2.tree.lo))
    for a, b in zip(_leaves(m1.params), _leaves(m2.params)):
        assert np.array_equal(a, b)


def _leaves(params):
    import jax

    return [np.asarray(a) for a in jax.tree_util.tree_leaves(params)]


def _tree_and_report(child_samples, err, min_samples=1000):
    tree = partition.root_tree([0, 0, 0], [4, 1, 1])
    tree, _ = partition.split_leaves(tree, [0])
    tree, _ = partition.split_leaves(tree, [0, 1])  # four leaves
    ids = list(range(len(child_samples)))
    report = {"starving": {"count": len(ids), "min_samples": min_samples, "leaf_ids": ids,
                           "child_samples": list(child_samples)},
              "leaf": {"err": np.asarray(err, np.float64)}}
    return tree, report


def test_views_follow_the_deficit_worst_leaf_first():
    tree, report = _tree_and_report([900, 0, 500, 990], [0.2, 0.9, 0.5, 0.1])
    nodes = np.asarray(tree.leaf_node)
    first = data_growth.FIRST_YIELD * 16 * 16  # 32 samples per view, first guess
    ids, counts, unfed = data_growth.plan(report, tree, 16, 16, {int(nodes[3]): 5.0})
    assert ids == [1, 2, 0, 3] and unfed == 0
    assert counts == [data_growth.MAX_VIEWS_PER_LEAF, int(np.ceil(500 / first)), int(np.ceil(100 / first)), 2]
    ids, counts, unfed = data_growth.plan(report, tree, 16, 16, {int(nodes[1]): 0.0})  # fed before, got nothing
    assert 1 not in ids and unfed == 1
    assert data_growth.plan(report, tree, 16, 16, {}, per_leaf=3)[1] == [3, 3, 3, 3]
    assert data_growth.plan({"starving": {"count": 0, "leaf_ids": []}}, tree, 16, 16, {}) == ([], [], 0)


def test_a_leaf_within_its_noise_is_never_fed():
    """A starving leaf whose error is within its noise floor (judged on validation or held-out
    samples) gets no views; the others keep theirs; all within: nothing to feed."""
    tree, report = _tree_and_report([900, 0, 500, 990], [0.2, 0.9, 0.5, 0.1])
    report["leaf"]["within_noise"] = np.array([False, True, False, True])
    ids, counts, unfed = data_growth.plan(report, tree, 16, 16, {})
    assert ids == [2, 0] and len(counts) == 2 and unfed == 0
    report["leaf"]["within_noise"] = np.ones(4, bool)
    assert data_growth.plan(report, tree, 16, 16, {}) == ([], [], 0)


def test_the_caps_cut_the_views():
    assert data_growth.admitted([4, 4, 4], 20) == [4, 4, 4]
    cut = data_growth.admitted([8, 4, 4], 8)
    assert sum(cut) <= 8 and cut[0] >= cut[1] >= 1
    assert data_growth.admitted([1, 1, 1], 2) == [1, 1, 0]  # the worst leaves keep theirs
    from rrf.scene.training_data import DataSpec

    spec = DataSpec({"train": 10, "val": 1, "test": 1}, {"train": 1, "val": 1, "test": 1}, 16, 16, 8, 8, 0)
    run = SimpleNamespace(spec=spec, fit_cfg=SimpleNamespace(time_budget_s=100.0),
                          data_fits=lambda s: s.lights["train"] * s.cameras["train"] <= 30)
    assert data_growth.budget_views(run, 10, 10, 0.0, 1.0) == (10, None)
    assert data_growth.budget_views(run, 40, 10, 0.0, 1.0) == (20, "data cap")  # 40 -> 20: 30 views fit
    assert data_growth.budget_views(run, 10, 10, 90.0, 1.0) == (5, "time budget")  # half of 100 - 90 s at 1 s a view
    assert data_growth.budget_views(run, 10, 10, 120.0, 1.0) == (0, "time budget")
    run.fit_cfg.time_budget_s = None  # no time cap: the data cap alone
    assert data_growth.budget_views(run, 10, 10, 1e9, 1.0) == (10, None)


def test_growth_and_a_fixed_view_count_are_refused_together(scenes, tmp_path):
    from rrf.realtime.training import train_scene

    with pytest.raises(ValueError, match="grow_data sizes the views"):
        train_scene(scenes("cornell_box"), _cfg(GROW + ["partition.grow_data=true", "partition.starving_views=2"]),
                    tmp_path / "bad")
    assert not (tmp_path / "bad").exists()  # refused before any run file


def test_the_time_cap_ends_a_round_s_trace(scenes, tmp_path):
    import time

    scene = scenes("cornell_box")
    box = (np.array([[-0.5, -0.5, -0.5]]), np.array([[0.5, 0.5, 0.5]]))
    views = starving.aimed_views(scene, box, 3, 8, 8, None, seed=1)
    past, traced = starving.views_dataset(scene, views, 4, 1, 0, until=time.perf_counter() - 1.0)
    assert traced == 1 and set(np.unique(past.view_id)) <= {0}  # one view at least, the rest cut
    every, traced = starving.views_dataset(scene, views, 4, 1, 0, cache=tmp_path / "grown")
    assert traced == 3 and every.fresh_seconds > 0 and len(list((tmp_path / "grown").glob("*.npz"))) == 3
    again, _ = starving.views_dataset(scene, views, 4, 1, 0, cache=tmp_path / "grown")
    assert again.fresh_seconds == 0.0 and np.array_equal(again.target, every.target)  # read back, not traced
    assert np.array_equal(past.target, every.target[every.view_id == 0])  # the same seeds


def test_a_fit_without_starving_leaves_records_why_nothing_was_added(scenes, tmp_path):
    from rrf.realtime.training import train_scene

    m = train_scene(scenes("cornell_box"), _cfg(["preset=debug", "partition.grow_data=true", "partition.min_samples=1",
                                                 f"data.cache_dir={tmp_path / 'data'}"]), tmp_path / "run")
    assert m["fit_report"]["starving"]["count"] == 0  # min_samples 1 starves no leaf
    g = m["fit_report"]["data_growth"]
    assert g["rounds"] == [] and g["stopped"] == "nothing starves" and g["views"] == 0
    assert m["views"]["train"] == g["base_views"]
