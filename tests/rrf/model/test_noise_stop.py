"""The noise stop rule of the adaptive fit (issue 13.2): the per-sample variance estimate from two
independent traces, the per-leaf noise floor, and leaves that stop splitting at the noise."""
import numpy as np
import pytest

from rrf.model import ensemble, train
from rrf.scene.training_data import noise_variance

ATT = (("position", 3), ("normal", 3))
KW = dict(hidden=(6,), optimizer="lm", error_threshold=0.03, lm_iterations=40, min_samples=40,
          bounds=([-1, -1, -1], [1, 1, 1]), progress=False, return_report=True)


def _inputs(n, rng):
    pos = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    return np.concatenate([pos, np.tile(np.array([[0, 1, 0]], np.float32), (n, 1))], 1)


def _signal(X, wavy: bool):
    """Constant, or a 2-D wave one 6-unit network cannot follow across the whole box."""
    y = 0.6 + 0.4 * np.sin(4 * X[:, :1]) * np.cos(4 * X[:, 2:3]) if wavy else np.ones((len(X), 1))
    return np.concatenate([y, 0.8 * y, 0.5 * y], 1)


def _data(wavy: bool, sigma: float, seed=0, n=1500, nv=600):
    """Training targets with noise, validation targets traced twice (independent noise)."""
    rng = np.random.default_rng(seed)
    X, Xv = _inputs(n, rng), _inputs(nv, rng)
    Y = _signal(X, wavy) + sigma * rng.normal(size=(n, 3))
    a, b = (_signal(Xv, wavy) + sigma * rng.normal(size=(nv, 3)) for _ in range(2))
    return X, Y.astype(np.float32), Xv, a.astype(np.float32), noise_variance(a, b)


def test_noise_variance_is_unbiased():
    """0.5 (a - b)^2 of two independent estimates averages to the known variance (also when it
    varies per sample), within 4 standard errors: 0.5 (a - b)^2 = var * chi2_1, whose std is sqrt(2) var."""
    rng = np.random.default_rng(3)
    n = 40000
    var = rng.uniform(0.01, 0.2, (n, 3)) ** 2
    mean = rng.uniform(0, 5, (n, 3))
    a, b = (mean + np.sqrt(var) * rng.normal(size=(n, 3)) for _ in range(2))
    est = noise_variance(a, b)
    se = np.sqrt(2 * np.sum(var ** 2)) / var.size
    assert abs(est.mean() - var.mean()) < 4 * se, (est.mean(), var.mean(), se)
    one = np.full((n, 3), 0.3 ** 2)
    a, b = (1.0 + 0.3 * rng.normal(size=(n, 3)) for _ in range(2))
    assert abs(noise_variance(a, b).mean() / 0.09 - 1) < 4 * np.sqrt(2 / one.size)


def test_leaf_noise_floor_matches_loop_and_the_error_of_the_true_function():
    """per_leaf_noise_floor against a Python loop over leaves, and (analytic) against the rel_l2
    that the noise-free function itself has on noisy targets."""
    rng = np.random.default_rng(4)
    n, L = 30000, 5
    leaf = rng.integers(0, L, n)
    leaf[leaf == 3] = 0  # one empty leaf
    s = rng.uniform(0.5, 2, (n, 3))
    sig = 0.05 + 0.05 * leaf[:, None]
    a, b = (s + sig * rng.normal(size=(n, 3)) for _ in range(2))
    v = noise_variance(a, b)
    got = train.per_leaf_noise_floor(v, a, leaf, L)
    for l in range(L):
        m = leaf == l
        if not m.any():
            assert np.isnan(got[l])
            continue
        assert got[l] == pytest.approx(np.sqrt(v[m].sum() / (a[m] ** 2).sum()), rel=1e-12)
        true_err = train.per_leaf_errors(s[m], a[m], np.zeros(m.sum(), int), 1)["rel_l2"][0]
        assert got[l] == pytest.approx(true_err, rel=0.03)  # ~1.6 % standard error at ~6000 x 3 samples


def test_noise_only_leaves_stop_before_the_budget():
    """Constant target plus Gaussian noise (rel. noise 0.1 > threshold 0.03): without the rule the
    tree grows to the budget chasing noise; with it the root already sits at its noise floor."""
    X, Y, Xv, Yv, Vv = _data(wavy=False, sigma=0.1)
    off, rep_off = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, max_leaves=8, **KW)
    on, rep_on = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, max_leaves=8, noise_factor=1.5, val_noise_var=Vv, **KW)
    assert off.num_leaves == 8 and not rep_off["passed"]
    assert on.num_leaves == 1 and rep_on["passed"] and rep_on["leaves_within_noise"] == 1
    assert rep_on["leaves_stopped_by"]["noise"] == 1 and rep_on["leaf"]["stopped_by"] == ["noise"]
    by = rep_off["leaves_stopped_by"]  # chasing the noise, every leaf ends at the leaf budget
    assert by["max_leaves"] == 8 and sum(by.values()) == 8
    floor = rep_on["leaf"]["noise_floor"][0]
    assert floor == pytest.approx(0.1 * np.sqrt(3 / (1 + 0.64 + 0.25)), rel=0.1)  # sigma / rms signal
    assert rep_on["leaf"]["err"][0] == pytest.approx(floor, rel=0.1)  # the constant is learnt: noise is all that is left
    assert rep_on["val_rel_l2"] <= rep_off["val_rel_l2"] * 1.02  # the splits bought nothing


def test_a_signal_above_the_noise_still_splits():
    """A wave (amplitude 0.4) under noise 0.02: the root's error is far above its floor, so it splits;
    the leaves then stop at the noise, before the budget, with a lower validation error than the root."""
    X, Y, Xv, Yv, Vv = _data(wavy=True, sigma=0.02)
    one, rep1 = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, max_leaves=1, noise_factor=1.5, val_noise_var=Vv, **KW)
    assert rep1["leaf"]["err"][0] > 1.5 * rep1["leaf"]["noise_floor"][0]
    many, rep = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, max_leaves=16, noise_factor=1.5, val_noise_var=Vv, **KW)
    off, _ = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, max_leaves=16, **KW)
    assert 2 <= many.num_leaves < off.num_leaves == 16
    assert rep["passed"] and rep["val_rel_l2"] < 0.5 * rep1["val_rel_l2"]
    assert rep["leaves_stopped_by"]["noise"] + rep["leaves_stopped_by"]["error_threshold"] == many.num_leaves


def test_the_fit_says_which_tree_limit_stopped_each_leaf():
    """A wave no small tree can follow: at max_depth 1 both leaves stop at the depth; with min_samples
    above what half the box holds the root stops there; counts match the per-leaf reasons; and the
    renderer-side summary names the limit."""
    from rrf.realtime.training import stop_summary

    X, Y, Xv, Yv, _ = _data(wavy=True, sigma=0.0)
    kw = {**KW, "error_threshold": 1e-4}
    m, rep = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, max_leaves=16, max_depth=1, **{k: v for k, v in kw.items()})
    assert m.num_leaves == 2 and rep["leaf"]["stopped_by"] == ["max_depth", "max_depth"]
    assert rep["leaves_stopped_by"] == {"error_threshold": 0, "noise": 0, "max_depth": 2, "max_leaves": 0, "min_samples": 0}
    m, rep = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, max_leaves=16, **{**kw, "min_samples": 1200})
    assert m.num_leaves == 1 and rep["leaf"]["stopped_by"] == ["min_samples"]
    line = stop_summary({"leaves_stopped_by": rep["leaves_stopped_by"]})
    assert "1 stopped by partition.min_samples" in line and "a tree limit" in line


def test_noise_rule_refuses_missing_or_bad_variances():
    X, Y, Xv, Yv, Vv = _data(wavy=False, sigma=0.1, n=200, nv=50)
    with pytest.raises(ValueError, match="needs validation data and val_noise_var"):
        ensemble.fit_rrf(X, Y, Xv, Yv, ATT, noise_factor=1.5, **KW)
    with pytest.raises(ValueError, match="val_noise_var must be"):
        ensemble.fit_rrf(X, Y, Xv, Yv, ATT, noise_factor=1.5, val_noise_var=Vv[:10], **KW)
    with pytest.raises(ValueError, match="negative"):
        ensemble.fit_rrf(X, Y, Xv, Yv, ATT, noise_factor=1.5, val_noise_var=-Vv, **KW)
    with pytest.raises(ValueError, match="noise_factor must be >= 0"):
        ensemble.FitConfig(noise_factor=-1.0)


def test_second_trace_shards_complete_an_old_cache(scenes, tmp_path):
    """A cache made without the second estimate is completed by tracing only it: the data shards
    are not rewritten, the noise shard has the same pixels and another seed's values, a rerun reuses
    it, and the variance it gives on Mitsuba targets is of the order the two traces differ by."""
    from rrf.scene.training_data import DataSpec, generate_split

    scene = scenes("cornell_box")
    spec = DataSpec(lights={"train": 1, "val": 2, "test": 1}, cameras={"train": 1, "val": 1, "test": 1},
                    width=8, height=8, spp=8, views_per_shard=1, seed=0)
    old = generate_split(scene, spec, "val", tmp_path, progress=False)
    assert old.target_b is None
    (root,) = tmp_path.iterdir()
    data_mtimes = {p.name: p.stat().st_mtime_ns for p in root.glob("val_0*.npz")}
    new = generate_split(scene, spec, "val", tmp_path, noise=True, progress=False)
    assert {p.name: p.stat().st_mtime_ns for p in root.glob("val_0*.npz")} == data_mtimes
    noise_files = sorted(p.name for p in root.glob("val_noise_*.npz"))
    assert noise_files == ["val_noise_0000.npz", "val_noise_0001.npz"]
    np.testing.assert_array_equal(new.target, old.target)
    assert new.target_b.shape == new.target.shape and not np.array_equal(new.target_b, new.target)
    mt = {n: (root / n).stat().st_mtime_ns for n in noise_files}
    again = generate_split(scene, spec, "val", tmp_path, noise=True, progress=False)
    np.testing.assert_array_equal(again.target_b, new.target_b)
    assert {n: (root / n).stat().st_mtime_ns for n in noise_files} == mt and again.fresh_seconds == 0.0
    v = noise_variance(new.target, new.target_b)
    assert np.all(np.isfinite(v)) and v.mean() > 0
