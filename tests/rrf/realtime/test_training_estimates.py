"""A run whose estimated data or model exceeds the caps is refused before any work: the
estimates against an independent count, each refusal's one line naming its estimate and cap,
and through the train_rrf command line: exit 2, one ``error:`` line, nothing written (no dataset
shard, no run directory)."""
from __future__ import annotations

import subprocess
import sys

import pytest

from rrf.model import ensemble, mlp
from rrf.model.ensemble import leaf_cap
from rrf.realtime.training import check_estimates
from rrf.scene.training_data import DataSpec

SPLITS = {"train": 24 * 6, "val": 8, "test": 8}


def _spec(width=48, height=48):
    return DataSpec(lights={s: n for s, n in SPLITS.items()}, cameras={s: 1 for s in SPLITS}, width=width,
                    height=height, spp=16, views_per_shard=8, seed=0)


def _cfg(**kw):
    base = dict(hidden=(20, 10), optimizer="adam", adam_steps=1500, max_leaves=64, max_samples_per_leaf=4096,
                time_budget_s=3600.0, memory_bytes=8 * 10 ** 9)
    return ensemble.FitConfig(**{**base, **kw})


def test_estimates_match_an_independent_count():
    est = check_estimates(_spec(), _cfg())
    samples = (144 + 8 + 8) * 48 * 48
    # 19 stored floats (position, view, light, normal, diffuse, specular, roughness), target and its
    # second estimate, three int64 ids, a design row of 23 floats (the 19 and to_light's 4)
    assert est["data_bytes"] == samples * (4 * (19 + 6 + 23) + 24)
    C = 4096
    P = mlp.num_params(23, (20, 10))
    per_leaf = 3 * C * 29 * 4 + 3 * C * 33 * 4 + 16 * P + 4 * (46 + 4)
    assert est["model_bytes"] == int(64 * per_leaf + 8.0 * 144 * 48 * 48 * 1.2 ** 3)
    flops = 1500 * 3 * 2 * (23 * 20 + 20 * 10 + 10 * 3) * C
    assert est["first_round_s"] == pytest.approx(flops / leaf_cap.ASSUMED_PEAK_FLOPS)
    assert est["memory_source"] == "backend.memory_gb" and est["memory_bytes"] == 8 * 10 ** 9


def test_data_over_its_cap_is_refused_naming_estimate_and_cap():
    with pytest.raises(ValueError) as e:  # 80 MB of data, 25 MB cap
        check_estimates(_spec(), _cfg(memory_bytes=50 * 10 ** 6))
    msg = str(e.value)
    assert "training data is estimated at up to 0.0796 GB" in msg and "cap 0.025 GB" in msg and "\n" not in msg


def test_model_over_its_cap_is_refused():
    with pytest.raises(ValueError, match=r"model's fit is estimated at .* \(4096 leaves .* over its cap 1 GB"):
        check_estimates(_spec(), _cfg(max_leaves=4096, memory_bytes=2 * 10 ** 9))
    check_estimates(_spec(), _cfg(max_leaves=64, memory_bytes=2 * 10 ** 9))  # the default cap fits


def test_derived_leaf_cap_needs_room_for_one_leaf():
    check_estimates(_spec(), _cfg(max_leaves=None, memory_bytes=2 * 10 ** 9))
    with pytest.raises(ValueError, match="1 leaves of 4096 samples"):
        check_estimates(_spec(8, 8), _cfg(max_leaves=None, memory_bytes=5 * 10 ** 6))


def test_first_round_over_the_time_budget_is_refused():
    with pytest.raises(ValueError, match=r"first round is estimated at .* over the time cap partition.time_budget_s=1e-05 s"):
        check_estimates(_spec(), _cfg(time_budget_s=1e-5))  # 2.5e10 FLOP: 2.5e-4 s at the assumed rate
    check_estimates(_spec(), _cfg(time_budget_s=None))  # no budget, no time cap


@pytest.mark.parametrize("override, words", [
    ("backend.memory_gb=0.001", "training data is estimated at up to"),
    ("partition.time_budget_s=1e-9", "first round is estimated at"),
])
def test_train_rrf_refuses_before_any_output(tmp_path, override, words):
    run = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "experiments.train_rrf", "scene=cornell_box", "preset=debug", override,
                        f"data.cache_dir={tmp_path / 'data'}", f"hydra.run.dir={run}"],
                       capture_output=True, text=True, timeout=300)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0], p.stderr[-2000:]
    assert "cap" in lines[0]
    assert list(tmp_path.iterdir()) == []  # no dataset shard, no run directory, no Hydra record
