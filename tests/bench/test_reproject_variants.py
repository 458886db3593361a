"""bench.variants (bench.reproject.variants): the settings built over the command's reproject section,
bad names and keys refused before anything runs, and one measurement on a tiny synthetic case."""
import numpy as np
import pytest
from omegaconf import OmegaConf

from bench.reproject.ground_truth import CaseFrames
from bench.reproject.variants import BASE, measure_variants, settings, variants_lines
from reproject.synthetic import demo_scene

REPROJECT = {"eps1": 0.5, "iterations": 3}


def _section(**kw):
    from experiments.schema_sections import ReprojectConfig

    cfg = OmegaConf.structured(ReprojectConfig)
    return OmegaConf.merge(cfg, kw)


def test_settings_apply_the_keys_over_the_section():
    got = settings(_section(iterations=2), {"k2": {"coarse_levels": 2, "coarse_only": True}, "nodual": {"init_dual": False}})
    assert list(got) == [BASE, "k2", "nodual"]
    assert got[BASE].iterations == 2 and got["k2"].iterations == 2 and got["k2"].coarse_only and got["k2"].coarse_levels == 2
    assert got["nodual"].dual is False and got[BASE].dual is True


@pytest.mark.parametrize("variants", [{"default": {"iterations": 2}}, {"x": {"no_such_key": 1}},
                                      {"x": {"coarse_only": True}}])
def test_bad_variants_refuse(variants):
    with pytest.raises(ValueError):
        settings(_section(), variants)


def test_variants_need_the_timing_case():
    from bench.reproject.run import check_section

    b = OmegaConf.create({"ns": [2], "ablation_ns": [4], "repeats": 1, "speeds": {"a": 1.0}, "variants": {"x": {}},
                          "timing": False, "variant_rounds": 3})
    with pytest.raises(ValueError, match="timing"):
        check_section(b)


def test_measure_variants_on_a_synthetic_case():
    scene = demo_scene(32, 48)
    prev, nxt = scene.frames()
    n = 4
    gts = {n: list(scene.ground_truth(n))}
    edges = {n: [np.zeros((32, 48), bool)] * (n - 1)}
    fr = CaseFrames(prev, nxt, gts, edges, {}, {"max_px": 3.0}, [], 1)
    params = settings(_section(), {"k1": {"coarse_levels": 1, "coarse_only": True}})
    res = measure_variants(fr, n, {"width": 48, "height": 32}, params, 2)
    assert list(res["settings"]) == [BASE, "k1"]
    for r in res["settings"].values():
        assert len(r["psnr"]) == len(r["psnr_inner"]) == len(r["extra_pixels"]) == n - 1
        assert r["cpu_ms"]["median"] > 0 and all(p > 15 for p in r["psnr"])
    md = "\n".join(variants_lines(res))
    assert "| `k1` |" in md and "2 interleaved rounds" in md
