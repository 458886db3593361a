"""The noise stop for leaves with too few validation samples (FitConfig.holdout_share, issue 35):
such a leaf is judged on held-out training samples against its ancestors' noise floor, so a leaf
that holds only noise stops there instead of splitting to the tree's limits; a leaf with structure
above its noise still splits; a leaf nothing can measure stops as ``unjudged``."""
import numpy as np
import pytest

from rrf.model import ensemble, partition
from rrf.model.ensemble.fit import held_out
from rrf.model.ensemble.leaf_errors import ancestor_noise_floor, node_parents
from rrf.scene.training_data import noise_variance

ATT = (("position", 3), ("normal", 3))
KW = dict(hidden=(6,), optimizer="lm", error_threshold=0.03, lm_iterations=40, min_samples=200, max_leaves=12,
          noise_factor=1.5, bounds=([-1, -1, -1], [1, 1, 1]), progress=False, return_report=True)
SIGMA = 0.05  # target noise per channel; relative noise about 0.063 > the 0.03 threshold


def _inputs(pos):
    return np.concatenate([pos, np.tile(np.array([[0, 1, 0]], np.float32), (len(pos), 1))], 1).astype(np.float32)


def _signal(X, wavy_right: bool):
    """A wave along x on the left half (above the noise: the root must split); on the right half a
    constant (nothing but noise to fit) or the same wave (structure above the noise)."""
    x = X[:, :1]
    wave = 1.0 + 0.8 * np.sin(8 * x) * np.cos(5 * X[:, 2:3])
    y = np.where((x < 0) | wavy_right, wave, 1.0)
    return np.concatenate([y, 0.8 * y, 0.5 * y], 1)


def _data(wavy_right: bool, seed=0, n=6000, nv_left=800, nv_right=6):
    """Training targets everywhere; validation targets (traced twice) almost all on the left half,
    so the right half's leaves hold fewer than min_val_samples (16) of them."""
    rng = np.random.default_rng(seed)
    X = _inputs(rng.uniform(-1, 1, (n, 3)))
    pv = rng.uniform(-1, 1, (nv_left + nv_right, 3))
    pv[:nv_left, 0] = -np.abs(pv[:nv_left, 0])
    pv[nv_left:, 0] = np.abs(pv[nv_left:, 0])
    Xv = _inputs(pv)
    Y = _signal(X, wavy_right) + SIGMA * rng.normal(size=(n, 3))
    a, b = (_signal(Xv, wavy_right) + SIGMA * rng.normal(size=(len(Xv), 3)) for _ in range(2))
    return X, Y.astype(np.float32), Xv, a.astype(np.float32), noise_variance(a, b)


def _right(model):
    """Leaf ids whose box lies in x >= 0."""
    lo, _ = model.tree.leaf_boxes()
    return np.flatnonzero(np.asarray(lo)[:, 0] >= 0)


@pytest.fixture(scope="module")
def noise_right():
    X, Y, Xv, Yv, Vv = _data(wavy_right=False)
    off = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, val_noise_var=Vv, **KW)
    on = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, val_noise_var=Vv, holdout_share=0.125, **KW)
    return off, on


def test_a_noise_only_leaf_with_few_val_samples_stops_on_its_holdout(noise_right):
    """Without the hold-out the right half (6 validation samples) is judged on its training error,
    about the noise (0.063) > 0.03, so it splits; with it, it is judged on its held-out samples
    against the root's floor and stops at the noise as one leaf."""
    (m_off, r_off), (m_on, r_on) = noise_right
    assert len(_right(m_off)) >= 3  # the rule reverted: the noise is chased
    (right,) = _right(m_on)
    leaf = r_on["leaf"]
    assert leaf["stopped_by"][right] == "noise" and leaf["judged_on"][right] == "holdout"
    assert leaf["val_count"][right] < 16 <= leaf["holdout_count"][right]
    floor = leaf["noise_floor"][right]
    rel_noise = SIGMA * np.sqrt(3 / (1 + 0.64 + 0.25))  # sigma over the constant's rms
    assert floor == pytest.approx(rel_noise, rel=0.25)  # the root's floor; the wave's rms is about the constant's
    assert floor < leaf["err"][right] <= 1.5 * floor
    assert r_on["starving"]["count"] == 0 or right not in r_on["starving"]["leaf_ids"]


def test_the_report_counts_the_measures_and_the_noise_stops(noise_right):
    _, (m, rep) = noise_right
    on = rep["leaf"]["judged_on"]
    assert rep["leaves_judged_on"] == {k: on.count(k) for k in ("val", "holdout", "train", "unjudged")}
    assert sum(rep["leaves_judged_on"].values()) == m.num_leaves and rep["leaves_judged_on"]["train"] == 0
    stops = rep["noise_stops_on"]
    assert stops["val"] + stops["holdout"] == rep["leaves_stopped_by"]["noise"] and stops["holdout"] >= 1
    assert rep["holdout_share"] == 0.125 and rep["holdout_samples"] == int(held_out(6000, 0, 0.125).sum())
    assert sum(rep["leaves_stopped_by"].values()) == m.num_leaves


def test_a_leaf_with_structure_above_its_noise_still_splits():
    """The same wave on the right half: judged on its held-out samples, it is far above its floor
    and splits, ending below the one-leaf error there."""
    X, Y, Xv, Yv, Vv = _data(wavy_right=True)
    m, rep = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, val_noise_var=Vv, holdout_share=0.125, **KW)
    right = _right(m)
    assert len(right) >= 2
    assert all(rep["leaf"]["judged_on"][l] == "holdout" for l in right)


def test_a_leaf_nothing_measures_stops_unjudged():
    """With a hold-out too small to hold 16 samples in the right half, its leaf cannot be judged and
    stops (``unjudged``) instead of splitting on its training error."""
    X, Y, Xv, Yv, Vv = _data(wavy_right=False)
    m, rep = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, val_noise_var=Vv, holdout_share=0.002, **KW)
    (right,) = _right(m)
    assert rep["leaf"]["stopped_by"][right] == "unjudged" and rep["leaf"]["judged_on"][right] == "unjudged"
    assert rep["leaves_stopped_by"]["unjudged"] == 1 and rep["limits"]["limited_by"]["unjudged"] == 1
    from rrf.realtime.training import stop_summary

    assert "1 unjudged (too few validation and held-out samples)" in stop_summary(
        {"leaves_stopped_by": rep["leaves_stopped_by"]})


def test_held_out_samples_train_no_leaf_and_keep_their_draw_as_data_grows():
    h = held_out(5000, 3, 0.125)
    assert h[:3000].tolist() == held_out(3000, 3, 0.125).tolist()
    assert abs(h.mean() - 0.125) < 4 * np.sqrt(0.125 * 0.875 / 5000)
    assert held_out(10, 3, 0.0) is None
    with pytest.raises(ValueError, match="holdout_share"):
        ensemble.FitConfig(holdout_share=1.0)
    assert "holdout_share" not in ensemble.FitConfig().fit_key()  # the default fit's keys stay as they were
    assert ensemble.FitConfig(holdout_share=0.125).fit_key()["holdout_share"] == 0.125


def test_ancestor_floor_matches_a_walk_up_the_tree():
    """ancestor_noise_floor against a per-leaf loop that walks up the parents, on an uneven tree."""
    rng = np.random.default_rng(1)
    tree = partition.root_tree([0, 0, 0], [1, 1, 1])
    for _ in range(5):
        tree, _ = partition.split_leaves(tree, rng.choice(tree.num_leaves, max(1, tree.num_leaves // 2), replace=False))
    n = 400
    pos = rng.uniform(0, 1, (n, 3)) ** 3  # crowded in one corner: some leaves hold few samples
    leaf = np.asarray(partition.lookup(tree, pos.astype(np.float32)))
    var, ref = rng.uniform(0, 0.1, (n, 3)), rng.uniform(0.5, 1, (n, 3))
    got = ancestor_noise_floor(tree, var, ref, leaf, 16)
    parent = node_parents(tree)
    node_of = np.asarray(tree.leaf_node)
    lo, hi = np.asarray(tree.lo), np.asarray(tree.hi)
    for l in range(tree.num_leaves):
        m = node_of[l]
        while True:
            inside = np.isin(leaf, [k for k in range(tree.num_leaves)
                                    if np.all(lo[node_of[k]] >= lo[m]) and np.all(hi[node_of[k]] <= hi[m])])
            if inside.sum() >= 16 or m == 0:
                break
            m = parent[m]
        want = np.sqrt(var[inside].sum() / (ref[inside] ** 2).sum()) if inside.sum() >= 16 else np.nan
        np.testing.assert_allclose(got[l], want, rtol=1e-12)


def test_a_noise_only_leaf_does_not_starve():
    """At a min_samples the right half's children cannot reach, the right leaf starves (data growth
    would feed it) when judged on its training error, and does not when judged on its hold-out."""
    X, Y, Xv, Yv, Vv = _data(wavy_right=False)
    kw = {**KW, "min_samples": 2000}
    (m_off, r_off), (m_on, r_on) = (ensemble.fit_rrf(X, Y, Xv, Yv, ATT, val_noise_var=Vv, holdout_share=h, **kw)
                                    for h in (0.0, 0.125))
    (off,), (on,) = _right(m_off), _right(m_on)
    assert off in r_off["starving"]["leaf_ids"] and r_off["leaf"]["stopped_by"][off] == "min_samples"
    assert on not in r_on["starving"]["leaf_ids"] and r_on["leaf"]["stopped_by"][on] == "noise"


def test_the_excess_test_rarely_fails_a_leaf_that_is_exactly_its_noise():
    """2,000 leaves of 30 noisy samples each, predicted by the exact function: err^2 exceeds the
    floor^2 in about half of them (a plain noise_factor 1 fails those), but by more than 2 of its
    standard errors (excess_se) in few (a one-sided 2-sigma test: about 2.3 %, more for the skew of
    30 squared terms; bound 6 %). Against a brute-force per-leaf loop too."""
    from rrf.model import train
    from rrf.model.ensemble.leaf_errors import excess_se

    rng = np.random.default_rng(7)
    L, n = 2000, 30
    leaf = np.repeat(np.arange(L), n)
    s = rng.uniform(0.2, 1.0, (L * n, 3))
    a, b = (s + 0.1 * rng.normal(size=s.shape) for _ in range(2))
    var = noise_variance(a, b)
    terms = ((s - a) ** 2).sum(1) - var.sum(1)
    se = excess_se(terms, a, leaf, L)
    err2 = train.per_leaf_errors(s, a, leaf, L)["rel_l2"] ** 2
    floor2 = train.per_leaf_noise_floor(var, a, leaf, L) ** 2
    for l in (0, 17, L - 1):
        t = terms[leaf == l]
        want = np.sqrt(n * t.var(ddof=1)) / (a[leaf == l] ** 2).sum()
        assert se[l] == pytest.approx(want, rel=1e-10)
        assert err2[l] - floor2[l] == pytest.approx(t.sum() / (a[leaf == l] ** 2).sum(), rel=1e-9)
    assert 0.3 < np.mean(err2 > floor2) < 0.7
    assert np.mean(err2 > floor2 + 2 * se) < 0.06


def test_noise_z_stops_a_noise_only_leaf_its_few_samples_cannot_clear():
    """A constant under noise, measured on 24 validation samples, at noise_factor 1: the root's error
    exceeds its floor by chance (seed chosen so), so the plain rule splits it; with noise_z 2 the
    excess is within two standard errors and the root stops on the noise. A wave far above the
    noise still splits with noise_z 2."""
    kw = {**KW, "noise_factor": 1.0, "max_leaves": 4}
    rng = np.random.default_rng(11)
    X = _inputs(rng.uniform(-1, 1, (3000, 3)))
    Xv = _inputs(rng.uniform(-1, 1, (24, 3)))
    Y = (1.0 + SIGMA * rng.normal(size=(3000, 3))).astype(np.float32)
    a, b = (1.0 + SIGMA * rng.normal(size=(24, 3)) for _ in range(2))
    Yv, Vv = a.astype(np.float32), noise_variance(a, b)
    m0, r0 = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, val_noise_var=Vv, **{**kw, "max_leaves": 1})
    assert r0["leaf"]["err"][0] > r0["leaf"]["noise_floor"][0] and r0["leaf"]["stopped_by"] == ["max_leaves"]
    assert ensemble.fit_rrf(X, Y, Xv, Yv, ATT, val_noise_var=Vv, **kw)[0].num_leaves > 1
    m2, r2 = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, val_noise_var=Vv, noise_z=2.0, **kw)
    assert m2.num_leaves == 1 and r2["leaf"]["stopped_by"] == ["noise"] and r2["noise_stops_by_margin"] == 1
    assert "noise_stops_by_margin" not in r0
    se = r2["leaf"]["excess_se"][0]
    assert r2["leaf"]["err"][0] ** 2 <= r2["leaf"]["noise_floor"][0] ** 2 + 2 * se
    Xw, Yw, Xvw, Yvw, Vvw = _data(wavy_right=True)
    mw, rw = ensemble.fit_rrf(Xw, Yw, Xvw, Yvw, ATT, val_noise_var=Vvw, noise_z=2.0, holdout_share=0.125, **KW)
    assert mw.num_leaves >= 4
