"""Views added where leaves starve (rrf.realtime.starving, partition.starving_views): the added views
look at their leaf's box, and a fit whose leaves starve at a tiny size gets more samples in them,
refits from its model, and records it in fit_report.views_added."""
from __future__ import annotations

import numpy as np
import pytest

from rrf.realtime import starving
from tests.paths import REPO


def _ray_hits_box(o, d, lo, hi) -> bool:
    """Slab test: the ray o + t d (t > 0) meets the box [lo, hi]."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - o) / d, (hi - o) / d
    tmin, tmax = np.nanmax(np.minimum(t1, t2)), np.nanmin(np.maximum(t1, t2))
    return bool(tmax >= max(tmin, 0.0))


def test_added_views_look_at_their_leaf(scenes):
    scene = scenes("cornell_box")
    lo = np.array([[-0.5, -0.5, -0.5], [0.1, 0.2, 0.0]])
    hi = np.array([[-0.2, -0.1, -0.1], [0.5, 0.5, 0.4]])
    views = starving.aimed_views(scene, (lo, hi), 3, 16, 12, None, seed=7, first_index=10)
    assert len(views) == 6 and [v.light_index for v in views] == list(range(10, 16))
    for k, v in enumerate(views):
        box = k // 3
        c = v.camera
        assert (c.width, c.height) == (16, 12)
        assert np.all(c.origin >= scene.camera_box[0]) and np.all(c.origin <= scene.camera_box[1])
        assert np.all(v.light >= scene.light_box[0]) and np.all(v.light <= scene.light_box[1])
        mid_lo, mid_hi = lo[box] + 0.25 * (hi[box] - lo[box]), lo[box] + 0.75 * (hi[box] - lo[box])
        assert np.all(c.target >= mid_lo - 1e-9) and np.all(c.target <= mid_hi + 1e-9)
        assert _ray_hits_box(c.origin, c.target - c.origin, lo[box], hi[box])  # the image centre sees the box
    again = starving.aimed_views(scene, (lo, hi), 3, 16, 12, None, seed=7, first_index=10)
    assert all(np.array_equal(a.camera.origin, b.camera.origin) for a, b in zip(views, again))  # same seed, same views


def _cfg(overrides):
    from hydra import compose, initialize_config_dir

    from experiments import config as _schema  # noqa: F401

    with initialize_config_dir(config_dir=str(REPO / "configs"), version_base=None):
        return compose(config_name="train_rrf", overrides=overrides)


STARVING = ["preset=debug", "partition.error_threshold=1e-4", "partition.noise_factor=0", "partition.min_samples=1500",
            "partition.max_depth=4", "partition.max_leaves=16", "train.iterations=10"]


def test_starving_leaves_get_more_samples_and_refit(scenes, tmp_path):
    from rrf.realtime.training import train_scene

    scene = scenes("cornell_box")
    cache = f"data.cache_dir={tmp_path / 'data'}"
    base = train_scene(scene, _cfg(STARVING + [cache]), tmp_path / "off")
    fed = train_scene(scene, _cfg(STARVING + [cache, "partition.starving_views=3"]), tmp_path / "on")
    ids = base["fit_report"]["starving"]["leaf_ids"]
    assert ids, base["fit_report"]["leaves_stopped_by"]  # the configuration starves leaves
    assert "views_added" not in base["fit_report"]
    rec = fed["fit_report"]["views_added"]
    assert rec["leaves"] == ids and rec["views"] == 3 * len(ids) and rec["samples"] > 0
    before, after = np.array(rec["samples_in_leaves_before"]), np.array(rec["samples_in_leaves_after"])
    assert np.all(after > before)  # every starving leaf got samples
    kids_before, kids_after = np.array(rec["samples_in_smaller_children_before"]), np.array(rec["samples_in_smaller_children_after"])
    assert np.all(kids_before <= before) and np.all(kids_after >= kids_before) and kids_after.sum() > kids_before.sum()
    assert fed["samples"]["train"] == base["samples"]["train"] + rec["samples"]
    assert rec["leaves_before"] == base["num_partitions"] and rec["leaves_after"] == fed["num_partitions"]
    assert fed["num_partitions"] >= base["num_partitions"]
    with pytest.raises(ValueError, match="starving_views must be >= 0"):
        train_scene(scene, _cfg(STARVING + [cache, "partition.starving_views=-1"]), tmp_path / "bad")


def test_the_smaller_child_is_aimed_at():
    from rrf.model import partition

    tree = partition.root_tree([0, 0, 0], [2, 1, 1])  # the split halves x at 1
    pos = np.array([[0.2, 0.5, 0.5]] * 5 + [[1.5, 0.5, 0.5]] * 2)
    lo, hi = starving.starved_children(tree, [0], pos)
    assert np.allclose(lo, [[1, 0, 0]]) and np.allclose(hi, [[2, 1, 1]])
    assert starving.samples_in_boxes(pos, (lo, hi)) == [2]


def test_added_views_are_bounded_by_the_data_cap(scenes, tmp_path):
    from rrf.realtime.training import train_scene

    scene = scenes("cornell_box")
    # memory for the data but not for 3 views more per starving leaf: fewer views are added
    m = train_scene(scene, _cfg(STARVING + [f"data.cache_dir={tmp_path / 'data'}", "partition.starving_views=1000",
                                            "backend.memory_gb=0.02"]), tmp_path / "capped")
    rec = m["fit_report"]["views_added"]
    assert 0 < rec["views"] < 1000 * len(rec["leaves"])
