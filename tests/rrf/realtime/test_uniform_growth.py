"""Uniform data growth (rrf.realtime.uniform_growth, partition.grow_views=uniform): the grown split
is the one a larger data.train_lights gives, bit for bit, its base shards linked rather than traced
again; on a tiny cornell_box fit whose leaves starve the rounds grow the lights, the leaves split,
and the record counts the data."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rrf.realtime import uniform_growth
from rrf.scene.training_data import DataSpec, generate_split, reuse_prefix_shards, same_views, spec_views
from tests.rrf.realtime.test_data_growth import GROW
from tests.rrf.realtime.test_starving_views import _cfg

SPEC = DataSpec(lights={"train": 2, "val": 1, "test": 1}, cameras={"train": 2, "val": 1, "test": 1}, width=12,
                height=12, spp=8, views_per_shard=2, seed=3)


def test_the_factor_follows_the_median_deficit_within_its_bounds():
    assert uniform_growth.growth_factor(np.array([500.0, 250.0, 800.0]), 1000) == pytest.approx(2.0)  # median 2x
    assert uniform_growth.growth_factor(np.array([900.0, 800.0, 700.0]), 1000) == pytest.approx(1000 / 800)
    assert uniform_growth.growth_factor(np.array([10.0, 0.0]), 1000) == uniform_growth.MAX_FACTOR
    assert uniform_growth.growth_factor(np.array([]), 1000) == 1.0
    assert uniform_growth.grown_lights(24, 2.0) == 48 and uniform_growth.grown_lights(24, 1.01) == 25
    assert uniform_growth.grown_lights(3, 1.0) == 4  # one more light at least


@pytest.mark.parametrize("layout", ["independent", "grid"])
def test_more_lights_begin_with_the_same_views(scenes, layout):
    scene = scenes("cornell_box")
    base = dataclasses.replace(SPEC, layout=layout)
    grown = dataclasses.replace(base, lights={**base.lights, "train": 5})
    a, b = spec_views(scene, base, "train"), spec_views(scene, grown, "train")
    assert len(b) == 10 and same_views(a, b[: len(a)])
    assert not same_views(a, b[1 : len(a) + 1])


def test_the_grown_split_equals_one_traced_from_scratch(scenes, tmp_path):
    """Linked base shards and the newly traced ones give the very split a fresh cache does."""
    scene = scenes("cornell_box")
    grown = dataclasses.replace(SPEC, lights={**SPEC.lights, "train": 3})  # 6 views: shards of 2, 2, 2
    generate_split(scene, SPEC, "train", tmp_path / "a", progress=False)
    assert reuse_prefix_shards(scene, SPEC, grown, "train", tmp_path / "a") == 2
    assert reuse_prefix_shards(scene, SPEC, grown, "train", tmp_path / "a") == 0  # already there
    linked = generate_split(scene, grown, "train", tmp_path / "a", progress=False)
    fresh = generate_split(scene, grown, "train", tmp_path / "b", progress=False)
    assert np.array_equal(linked.target, fresh.target) and np.array_equal(linked.view_id, fresh.view_id)
    for k in fresh.arrays:
        assert np.array_equal(linked.arrays[k], fresh.arrays[k]), k
    other = dataclasses.replace(grown, spp=16)  # another spp draws other samples: nothing is linked
    assert reuse_prefix_shards(scene, SPEC, other, "train", tmp_path / "a") == 0


@pytest.fixture(scope="module")
def runs(scenes, tmp_path_factory):
    """The tiny starving fit without growth and with uniform growth (same data cache)."""
    from rrf.realtime.training import train_scene

    tmp = tmp_path_factory.mktemp("uniform")
    cache = f"data.cache_dir={tmp / 'data'}"
    return {name: train_scene(scenes("cornell_box"), _cfg(GROW + [cache] + extra), tmp / name)
            for name, extra in (("off", []),
                                ("on", ["partition.grow_data=true", "partition.grow_views=uniform"]))}


def test_uniform_rounds_grow_the_lights_and_the_leaves_split(runs):
    off, on = runs["off"], runs["on"]
    g = on["fit_report"]["data_growth"]
    assert g["mode"] == "uniform" and g["rounds"], g
    first = g["rounds"][0]
    assert first["leaves_before"] == off["num_partitions"] and on["num_partitions"] > off["num_partitions"]
    assert first["factor"] == pytest.approx(uniform_growth.growth_factor(
        np.asarray(off["fit_report"]["starving"]["child_samples"], float), off["fit_report"]["starving"]["min_samples"]))
    assert g["stopped"] in ("nothing starves", "round limit", "data cap", "time budget")


def test_the_uniform_record_counts_the_data(runs):
    off, on = runs["off"], runs["on"]
    g = on["fit_report"]["data_growth"]
    assert g["views"] == sum(r["views"] for r in g["rounds"]) and g["samples"] == sum(r["samples"] for r in g["rounds"])
    assert on["samples"]["train"] == off["samples"]["train"] + g["samples"]
    assert on["views"]["train"] == off["views"]["train"] + g["views"]
    lights = [r["train_lights"] for r in g["rounds"]]
    assert lights == sorted(set(lights)) and g["train_lights"] == lights[-1]
    assert on["coverage"]["train"]["views"] == on["views"]["train"] > off["coverage"]["train"]["views"]
    for a, b in zip(g["rounds"], g["rounds"][1:]):
        assert b["leaves_before"] == a["leaves_after"]
        assert b["train_lights"] <= int(np.ceil(a["train_lights"] * uniform_growth.MAX_FACTOR))


def test_an_unknown_growth_rule_is_refused_in_one_line():
    from rrf.realtime.training import growth_options

    assert growth_options({"grow_data": True, "grow_views": "uniform"}) == (0, True, "uniform")
    with pytest.raises(ValueError, match="partition.grow_views must be one of aimed, uniform, got 'spread'"):
        growth_options({"grow_data": True, "grow_views": "spread"})
