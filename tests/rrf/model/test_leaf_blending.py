"""Render-time leaf blending (rrf/model/partition.py blend_*, rrf/model/ensemble/blending.py predict_*):
partition of unity, brute-force references, continuity across a split, exactness away from
boundaries, static shapes."""
import jax
import numpy as np
import pytest

from rrf.model import checkpoint, ensemble, features, mlp, partition
from rrf.model.ensemble import blending, grouped
from rrf.model.ensemble import model as ensemble_model

ATT = (("position", 3), ("normal", 3))


def _model(tree, seed=0, hidden=(6,), overlap=0.1):
    rng = np.random.default_rng(seed)
    L, D = tree.num_leaves, features.total_width(ATT)
    params = mlp.init_stacked(jax.random.split(jax.random.PRNGKey(seed), L), D, hidden)
    params = jax.tree_util.tree_map(lambda a: np.asarray(a) + 0.3 * rng.normal(size=a.shape).astype(np.float32), params)
    f = lambda *s: rng.uniform(*s).astype(np.float32)  # noqa: E731
    return ensemble.RRFModel(tree, params, f(-0.5, 0.5, (L, D)), f(0.5, 2.0, (L, D)), f(0, 1, (L, 3)),
                             f(0.5, 1.5, (L,)), ATT, hidden, 2.0, overlap)


def _irregular_tree():
    t = partition.uniform_tree([-1, -1, -1], [1, 1, 1], 2)
    t, _ = partition.split_leaves(t, [0, 2])
    t, _ = partition.split_leaves(t, [0, 5])
    return t  # leaves of different sizes: neighbours with different ramp widths


def _points(n, seed=1, r=1.2):
    rng = np.random.default_rng(seed)
    return rng.uniform(-r, r, (n, 6)).astype(np.float32)


def _dense(pairs, N, L):
    D = np.zeros((N, L))
    np.add.at(D, (pairs.row, pairs.leaf_of), pairs.weight)
    return D


@pytest.mark.parametrize("tree", [partition.uniform_tree([-1, -1, -1], [1, 1, 1], 3), _irregular_tree()],
                         ids=["uniform", "irregular"])
def test_weights_partition_of_unity_and_bruteforce(tree):
    table = partition.blend_table(tree, 0.1)
    X = _points(3000)
    pairs = partition.blend_lookup(tree, table, X[:, :3])
    W = _dense(pairs, len(X), tree.num_leaves)
    np.testing.assert_allclose(W.sum(axis=1), 1.0, atol=1e-6)
    assert np.all(pairs.weight > 0)
    assert np.all(pairs.leaf == partition.lookup_bruteforce(tree, X[:, :3]))
    counts = np.bincount(pairs.row, minlength=len(X))
    np.testing.assert_array_equal(counts, partition.support_count(table, X[:, :3], pairs.leaf))
    ref = partition.blend_weights_bruteforce(table, X[:, :3])  # Python loop over every leaf
    np.testing.assert_allclose(W, ref, atol=2e-6)
    assert (counts > 1).mean() > 0.1  # the test really blends
    # the inner boxes are conservative: every blended point was weighed
    assert pairs.boundary >= np.count_nonzero(counts > 1)


def test_flat_root_box_uses_the_exact_form():
    """A planar scene's root box has no extent along one axis (delta 0 there): the zone table keeps
    (lo, hi, delta) and the closed-box indicator instead of the ramp slopes, and the weights still
    equal the brute-force loop; a box with every ramp positive uses the slope form."""
    flat = partition.uniform_tree([-1, -1, 0.25], [1, 1, 0.25], 3)
    table = partition.blend_table(flat, 0.1)
    assert table.zramp is None and table.zbox is not None
    X = _points(2000, seed=5)
    X[::2, 2] = 0.25  # half the points on the plane, half clamped onto it
    pairs = partition.blend_lookup(flat, table, X[:, :3])
    W = _dense(pairs, len(X), flat.num_leaves)
    np.testing.assert_allclose(W, partition.blend_weights_bruteforce(table, X[:, :3]), atol=2e-6)
    assert (np.bincount(pairs.row, minlength=len(X)) > 1).mean() > 0.1
    solid = partition.blend_table(partition.uniform_tree([-1, -1, -1], [1, 1, 1], 3), 0.1)
    assert solid.zramp is not None and solid.zbox is None


def test_one_leaf_blends_to_the_unblended_prediction():
    """No leaf's support reaches another (the one-candidate path): every point alone, bit for bit."""
    m = _model(partition.root_tree([-1, -1, -1], [1, 1, 1]))
    X = _points(500)
    assert ensemble.model_blend_table(m).zcand.shape[1] == 1
    np.testing.assert_array_equal(np.asarray(ensemble.predict_blended(m, X)), np.asarray(ensemble.predict_grouped(m, X)))


def test_blended_prediction_equals_loop_over_leaves():
    m = _model(_irregular_tree())
    X = _points(1500, seed=2)
    W = partition.blend_weights_bruteforce(ensemble.model_blend_table(m), X[:, :3])
    per_leaf = np.stack([np.asarray(ensemble_model._gather_kernel(m.nets, np.full(len(X), l, np.int32), X, clip=m.clip))
                         for l in range(m.num_leaves)], axis=1)  # (N, L, 3)
    ref = np.einsum("nl,nlc->nc", W, per_leaf)
    np.testing.assert_allclose(np.asarray(ensemble.predict_blended(m, X)), ref, rtol=1e-5, atol=1e-5)


def test_equals_unblended_away_from_boundaries():
    m = _model(_irregular_tree())
    X = _points(4000, seed=3)
    table = ensemble.model_blend_table(m)
    pairs = partition.blend_lookup(m.tree, table, X[:, :3])
    alone = np.bincount(pairs.row, minlength=len(X)) == 1  # inside no other leaf's support
    assert np.all(pairs.weight[: len(X)][alone] == 1.0)
    assert 0.2 < alone.mean() < 0.95
    assert np.all(partition.support_count(table, X[alone, :3], pairs.leaf[alone]) == 1)
    np.testing.assert_array_equal(np.asarray(ensemble.predict_blended(m, X))[alone],
                                  np.asarray(ensemble.predict_grouped(m, X))[alone])
    # blending off (width 0 or a model trained without overlap): the unblended prediction everywhere
    np.testing.assert_array_equal(np.asarray(ensemble.predict_blended(m, X, width=0.0)),
                                  np.asarray(ensemble.predict_grouped(m, X)))


def test_continuous_across_the_split_plane():
    tree = partition.uniform_tree([-1, -1, -1], [1, 1, 1], 1)  # two leaves, split at x = 0
    m = _model(tree, seed=4)
    jumps = {}
    for h in (1e-2, 1e-3, 1e-4):
        x = h * np.arange(-300, 300, dtype=np.float64)  # one shape for every step: one compile
        X = np.zeros((x.size, 6), np.float32)
        X[:, 0], X[:, 1], X[:, 2], X[:, 5] = x, 0.3, -0.2, 1.0
        b = np.asarray(ensemble.predict_blended(m, X), np.float64)
        u = np.asarray(ensemble.predict_grouped(m, X), np.float64)
        jumps[h] = (np.abs(np.diff(b, axis=0)).max(), np.abs(np.diff(u, axis=0)).max())
    ub = jumps[1e-4][1]
    assert ub > 0.05  # the two networks disagree at the plane: a visible seam unblended
    assert jumps[1e-3][0] < 0.2 * jumps[1e-2][0] and jumps[1e-4][0] < 0.2 * jumps[1e-3][0]  # ~ O(h)
    assert jumps[1e-4][0] < 0.02 * ub


def _host_slots(pairs, L, plan, num_rows):
    """Reference: the host grouping of (point, leaf) pairs the renderer used before the device path
    (a stable numpy sort by leaf into the plan's tiles, grouped._sorted_slots)."""
    order, flat, tile_leaf, tiles_per = grouped._sorted_slots(pairs.leaf_of, L, plan.tile, plan.n_tiles)
    src = np.full(plan.n_tiles * plan.tile, num_rows, np.int32)
    src[flat] = pairs.row[order]
    slot_w = np.zeros(plan.n_tiles * plan.tile, np.float32)
    slot_w[flat] = pairs.weight[order]
    return src, slot_w, tile_leaf, int(tiles_per.sum())


def test_stable_ranks_equal_a_stable_sort():
    rng = np.random.default_rng(11)
    for K, P in ((5, 64), (58, 4096), (300, 2048)):
        key = rng.integers(0, K, P).astype(np.int32)
        key[: P // 3] = K - 1  # a long run of one key across blocks
        rank, counts = (np.asarray(a) for a in blending._stable_ranks(jax.numpy.asarray(key), K))
        order = np.argsort(key, kind="stable")
        ref = np.empty(P, np.int64)
        ref[order] = np.arange(P) - (np.cumsum(np.bincount(key, minlength=K)) - np.bincount(key, minlength=K))[key[order]]
        np.testing.assert_array_equal(rank, ref)
        np.testing.assert_array_equal(counts, np.bincount(key, minlength=K))


def test_device_slots_equal_the_host_grouping():
    m = _model(_irregular_tree(), seed=6)
    N = 3000
    X = _points(N, seed=7)
    active = np.random.default_rng(8).random(N) < 0.8
    slots = ensemble.blend_slots(m, X, active)
    pairs = partition.blend_lookup(m.tree, ensemble.model_blend_table(m), X[:, :3], rows=np.flatnonzero(active))
    src, w, tl, n_used = _host_slots(pairs, m.num_leaves, slots.plan, N)
    np.testing.assert_array_equal(np.asarray(slots.src), src)
    ps, pw = np.asarray(slots.pair_slot), np.asarray(slots.pair_w)
    used = ps < src.size  # each pair's slot: the slot's row is the pair's row, its weight the pair's
    np.testing.assert_array_equal(np.asarray(slots.pair_row)[used], src[ps[used]])
    slot_w = np.zeros(src.size, np.float32)
    slot_w[ps[used]] = pw[used]
    np.testing.assert_array_equal(slot_w, w)
    assert used.sum() == np.count_nonzero(src < N)
    np.testing.assert_array_equal(np.asarray(slots.tile_leaf), tl)
    assert int(slots.n_used) == n_used
    assert int(slots.boundary) == pairs.boundary and int(slots.extra) == pairs.row.size - active.sum()
    pred = ensemble.predict_slots(m, X, slots, active)
    assert np.all(pred[~active] == 0)
    np.testing.assert_allclose(pred[active], np.asarray(ensemble.predict_blended(m, X))[active], rtol=1e-6, atol=1e-7)


def test_pairs_beyond_the_room_redo_the_frame(caplog):
    """Room 1 (no slot for any extra pair): the frame is redone with the room it needs, never
    evaluated with pairs missing."""
    m = _model(_irregular_tree(), seed=10)
    X = _points(1024, seed=12)
    active = np.ones(len(X), bool)
    tight = ensemble.blend_slots(m, X, active, room=1)
    assert tight.extra_cap == 0 and int(tight.extra) > 0
    with caplog.at_level("WARNING", logger="rrf.model.ensemble"):
        pred = ensemble.predict_slots(m, X, tight, active)
    assert "redoing the frame" in caplog.text
    np.testing.assert_array_equal(pred, ensemble.predict_slots(m, X, ensemble.blend_slots(m, X, active), active))


def test_static_shapes_no_retrace_for_more_boundary_points():
    m = _model(_irregular_tree(), seed=5)
    N = 2048
    X0 = _points(N, seed=9)
    ensemble.predict_slots(m, X0, ensemble.blend_slots(m, X0, np.ones(N, bool)), np.ones(N, bool))
    before = (blending._blended_kernel._cache_size(), blending._blend_slots._cache_size())
    counts = []
    for spread in (0.1, 0.5, 1.0):  # many, some, few points near the x = 0 plane
        rng = np.random.default_rng(int(spread * 100))
        X = rng.uniform(-1, 1, (N, 6)).astype(np.float32)
        X[:, 0] = rng.normal(0.0, spread, N).clip(-1, 1)  # crowd the x = 0 plane
        active = rng.random(N) < 0.9
        slots = ensemble.blend_slots(m, X, active)
        assert int(slots.extra) <= slots.extra_cap  # within the plan's room (beyond it: one more compile)
        ensemble.predict_slots(m, X, slots, active)
        counts.append(int(slots.boundary))
    after = (blending._blended_kernel._cache_size(), blending._blend_slots._cache_size())
    assert len(set(counts)) == 3  # different numbers of boundary points ...
    assert after == before  # ... no new trace


def test_checkpoint_keeps_the_overlap(tmp_path):
    m = _model(partition.uniform_tree([-1, -1, -1], [1, 1, 1], 1), overlap=0.15)
    p = checkpoint.save_checkpoint(tmp_path / "m.npz", m)
    assert checkpoint.load_checkpoint(p).model.overlap == pytest.approx(0.15)


def test_bad_blend_width_is_refused():
    with pytest.raises(ValueError, match="blend width"):
        partition.blend_table(partition.uniform_tree([0, 0, 0], [1, 1, 1], 1), 0.1, 1.5)


def test_seam_figure_on_an_analytic_step():
    from bench.seams import boundary_pairs, seam_figure

    leaf = np.zeros((128, 32), int)
    leaf[:, 16:] = 1
    hit = np.ones((128, 32), bool)
    hit[0, :] = False
    p, q = boundary_pairs(leaf, hit)
    assert p.size == 127 and np.all(q - p == 1)  # one horizontal pair per hit row, none vertical
    true = np.broadcast_to((0.5 + 0.02 * np.arange(32))[None, :, None], (128, 32, 3)).copy()  # jump 0.02
    rng = np.random.default_rng(0)
    a, b = (true + rng.normal(0, 0.03, true.shape) for _ in range(2))  # references: noise above the jump
    f = seam_figure(true, a, b, p, q)
    assert f["ref_rms_noisy"] > 1.4 * 0.02
    assert f["ref_rms_denoised"] == pytest.approx(0.02, rel=0.25)  # the noise part removed
    assert f["ratio"] == pytest.approx(1.0, rel=0.25)
    seam = true.copy()
    seam[:, 16:] += 0.1  # a prediction with a seam
    assert seam_figure(seam, a, b, p, q)["ratio"] > 4
