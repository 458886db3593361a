"""Where a kd-tree leaf splits (rrf.model.partition.SPLIT_RULES): the samples' plane against a loop,
trees split at given planes against brute-force lookup, and a fit whose samples fill one half of its
root box (the box-middle split starves, the samples' split does not)."""
import numpy as np
import pytest

from rrf.model import ensemble, partition


def _plane_loop(lo, hi, pts):
    """The samples' plane by a Python loop over points and axes (the reference)."""
    inside = [p for p in pts if all(lo[a] <= p[a] <= hi[a] for a in range(3))]
    if len(inside) < 2:
        return partition.split_plane(lo, hi)
    ext = [max(p[a] for p in inside) - min(p[a] for p in inside) for a in range(3)]
    if max(ext) <= 0:
        return partition.split_plane(lo, hi)
    ax = ext.index(max(ext))
    low = min(p[ax] for p in inside)
    return ax, np.float32(np.float32(low) + np.float32(ext[ax]) * np.float32(0.5))


def test_samples_plane_matches_a_loop_and_ignores_points_outside():
    rng = np.random.default_rng(0)
    for trial in range(40):
        lo = rng.uniform(-2, 0, 3).astype(np.float32)
        hi = (lo + rng.uniform(0.5, 3, 3)).astype(np.float32)
        pts = rng.uniform(lo - 1, hi + 1, (int(rng.integers(0, 60)), 3)).astype(np.float32)
        pts[:, trial % 3] = np.float32(lo[trial % 3] + 0.1)  # flat: one axis spans nothing
        ax, s = partition.sample_split_plane(lo, hi, pts)
        ax_ref, s_ref = _plane_loop(lo, hi, pts)
        assert (ax, s) == (ax_ref, s_ref)
        assert lo[ax] <= s <= hi[ax]


def test_samples_plane_leaves_samples_on_both_sides_where_the_box_middle_does_not():
    lo, hi = np.zeros(3, np.float32), np.array([4, 1, 1], np.float32)
    pts = np.random.default_rng(1).uniform([0, 0, 0], [1.5, 1, 1], (500, 3)).astype(np.float32)  # x < 1.5 only
    ax, s = partition.split_plane(lo, hi)
    assert (ax, float(s)) == (0, 2.0) and not np.any(pts[:, 0] >= s)  # every sample left
    ax, s = partition.sample_split_plane(lo, hi, pts)
    assert ax == 0 and 0.7 < s < 0.8
    assert np.any(pts[:, 0] < s) and np.any(pts[:, 0] >= s)


def test_degenerate_samples_fall_back_to_the_box_middle():
    lo, hi = np.zeros(3, np.float32), np.array([1, 2, 1], np.float32)
    for pts in (np.zeros((0, 3)), np.array([[0.2, 0.3, 0.4]]), np.tile([[0.2, 0.3, 0.4]], (5, 1))):
        assert partition.sample_split_plane(lo, hi, pts) == partition.split_plane(lo, hi)


def test_trees_split_at_given_planes_look_up_as_brute_force():
    rng = np.random.default_rng(2)
    t = partition.root_tree([-1, -1, -1], [1, 2, 1])
    for _ in range(5):
        ids = rng.permutation(t.num_leaves)[: max(1, t.num_leaves // 2)]
        lo, hi = t.leaf_boxes()
        ax = rng.integers(0, 3, len(ids))
        s = rng.uniform(lo[ids, ax], hi[ids, ax]).astype(np.float32)
        t, origin = partition.split_leaves(t, ids, (ax, s))
        assert origin.shape == (t.num_leaves,)
    pts = rng.uniform([-2, -2, -2], [2, 3, 2], (3000, 3)).astype(np.float32)
    np.testing.assert_array_equal(np.asarray(partition.lookup(t, pts)), partition.lookup_bruteforce(t, pts))
    lo, hi = t.leaf_boxes()
    assert np.all(hi >= lo)
    with pytest.raises(ValueError, match="outside its leaf's box"):
        partition.split_leaves(t, [0], (np.array([0]), np.array([hi[0, 0] + 1.0], np.float32)))


def test_child_boxes_at_a_plane():
    t = partition.root_tree([0, 0, 0], [4, 1, 1])
    (a_lo, a_hi), (b_lo, b_hi) = partition.child_boxes(t, 0, (0, 0.75))
    np.testing.assert_array_equal(a_hi, [0.75, 1, 1])
    np.testing.assert_array_equal(b_lo, [0.75, 0, 0])
    for got, ref in zip(partition.child_boxes(t, 0), partition.child_boxes(t, 0, partition.split_plane([0, 0, 0], [4, 1, 1]))):
        np.testing.assert_array_equal(np.stack(got), np.stack(ref))


def _half_box_data(seed=0, n=3000, nv=800):
    """Samples on the floor y = -1 of a box [-1, 1]^3 whose x < 0 half alone holds them (declared
    bounds: the whole box), a signal one small network cannot follow."""
    rng = np.random.default_rng(seed)

    def inputs(k):
        p = np.stack([rng.uniform(-1, 0, k), np.full(k, -1.0), rng.uniform(-1, 1, k)], 1)
        return np.concatenate([p, np.tile([[0, 1, 0]], (k, 1))], 1).astype(np.float32)

    def signal(X):
        y = 0.6 + 0.4 * np.sin(9 * X[:, :1]) * np.cos(7 * X[:, 2:3])
        return np.concatenate([y, 0.8 * y, 0.5 * y], 1).astype(np.float32)

    X, Xv = inputs(n), inputs(nv)
    return X, signal(X), Xv, signal(Xv)


KW = dict(hidden=(6,), optimizer="lm", error_threshold=0.02, lm_iterations=30, min_samples=60, max_depth=3,
          bounds=([-1, -1, -1], [1, 1, 1]), progress=False, return_report=True)


def test_fit_with_the_samples_rule_splits_where_the_box_middle_starves():
    X, Y, Xv, Yv = _half_box_data()
    runs = {rule: ensemble.fit_rrf(X, Y, Xv, Yv, (("position", 3), ("normal", 3)), split_rule=rule, **KW)
            for rule in partition.SPLIT_RULES}
    (box_model, box_rep), (smp_model, smp_rep) = runs["box"], runs["samples"]
    # the box rule's planes cut x at 0 (every sample left) and then y at 0 (every sample below):
    # a leaf starves with an empty child and the fit ends above its target
    assert box_rep["starving"]["count"] >= 1 and min(box_rep["starving"]["child_samples"]) == 0
    assert smp_rep["starving"]["count"] == 0 and smp_rep["leaves_stopped_by"]["min_samples"] == 0
    leaf = np.asarray(partition.lookup(smp_model.tree, X[:, :3]))
    counts = np.bincount(leaf, minlength=smp_model.num_leaves)
    assert np.all(counts > 0), "a samples-rule leaf holds no training sample"
    assert smp_model.num_leaves > box_model.num_leaves
    assert smp_rep["val_rel_l2"] < box_rep["val_rel_l2"]


def test_the_rule_is_part_of_the_fit_key_and_checked():
    assert "split_rule" not in ensemble.FitConfig().fit_key()  # the box rule keys as fits made before it
    assert ensemble.FitConfig(split_rule="samples").fit_key()["split_rule"] == "samples"
    with pytest.raises(ValueError, match="unknown split_rule 'median'"):
        ensemble.FitConfig(split_rule="median")
