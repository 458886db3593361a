"""One-network fit, vmapped ensemble == per-leaf training, LM behaviour, determinism, resume."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rrf.model import checkpoint, ensemble, mlp, partition, train

HID = (8,)


def _f(x):
    return np.stack([np.sin(2 * x[:, 0]) * np.cos(x[:, 1]), 0.5 * x[:, 2] ** 2 + 0.3 * x[:, 0],
                     np.cos(x[:, 0] + x[:, 1] * x[:, 2])], 1).astype(np.float32)


def _leaves(counts=(120, 80, 100), seed=0):
    rng = np.random.default_rng(seed)
    Xs = [rng.uniform(-1, 1, (n, 3)).astype(np.float32) for n in counts]
    return Xs, [_f(x) for x in Xs]


def _init(L, seed=0):
    return mlp.init_stacked(jax.random.split(jax.random.PRNGKey(seed), L), 3, HID)


def _close(a, b, **kw):
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), **kw)


def _equal(a, b):
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_one_network_fits_smooth_function_lm():
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (400, 3)).astype(np.float32)
    Xt = rng.uniform(-1, 1, (400, 3)).astype(np.float32)
    data = train.pad_leaves([X], [_f(X)])
    p = mlp.init_stacked(jax.random.split(jax.random.PRNGKey(1), 1), 3, (16,))
    st = train.lm_train(train.lm_init(p), data, iterations=60)
    pred = mlp.apply(jax.tree_util.tree_map(lambda a: a[0], st.params), Xt)
    err = train.rel_l2(pred, _f(Xt))
    assert err < 0.025, err  # held-out relative L2 error below 2.5 % (measured 1.8 %)


@pytest.mark.parametrize("opt", ["adam", "lm"])
def test_vmapped_equals_each_leaf_alone(opt):
    Xs, Ys = _leaves()
    data = train.pad_leaves(Xs, Ys)
    p0 = _init(3)
    keys = jax.random.split(jax.random.PRNGKey(7), 3)
    run = (lambda s, d, k: train.adam_train(s, d, k, steps=40, lr=1e-2, batch_size=32)) if opt == "adam" \
        else (lambda s, d, k: train.lm_train(s, d, iterations=8))
    init = train.adam_init if opt == "adam" else train.lm_init
    together = run(init(p0), data, keys)
    C = data.W.shape[1]
    for i in range(3):
        d1 = train.pad_leaves([Xs[i]], [Ys[i]], capacity=C)
        p1 = jax.tree_util.tree_map(lambda a: a[i:i + 1], p0)
        alone = run(init(p1), d1, keys[i:i + 1])
        _close(jax.tree_util.tree_map(lambda a: a[i:i + 1], together.params), alone.params, rtol=1e-4, atol=1e-5)


def test_lm_monotone_and_beats_few_adam_steps():
    Xs, Ys = _leaves((120,))
    data = train.pad_leaves(Xs, Ys)
    p0 = _init(1, seed=2)
    l0 = float(train.leaf_losses(p0, data.X, data.Y, data.W)[0])
    st, hist = train.lm_train(train.lm_init(p0), data, iterations=15, return_history=True)
    h = np.asarray(hist[0])
    h = h[np.isfinite(h)]
    assert h[0] < l0 and np.all(np.diff(h) <= 0), h
    lm_loss = float(train.leaf_losses(st.params, data.X, data.Y, data.W)[0])
    assert lm_loss == pytest.approx(h[-1], rel=1e-4)
    sa = train.adam_train(train.adam_init(p0), data, jax.random.split(jax.random.PRNGKey(0), 1), steps=15, lr=1e-2)
    assert lm_loss < 0.2 * float(train.leaf_losses(sa.params, data.X, data.Y, data.W)[0])


def test_same_seed_same_parameters_bitwise():
    Xs, Ys = _leaves()
    data = train.pad_leaves(Xs, Ys)
    keys = jax.random.split(jax.random.PRNGKey(5), 3)
    a = train.adam_train(train.adam_init(_init(3, 9)), data, keys, steps=25, batch_size=32)
    b = train.adam_train(train.adam_init(_init(3, 9)), data, keys, steps=25, batch_size=32)
    _equal(a.params, b.params)
    a = train.lm_train(train.lm_init(_init(3, 9)), data, iterations=5)
    b = train.lm_train(train.lm_init(_init(3, 9)), data, iterations=5)
    _equal(a.params, b.params)


def _model_for(params, L):
    tree = partition.root_tree([-1, -1, -1], [1, 1, 1])
    for _ in range(L - 1):
        tree, _ = partition.split_leaves(tree, [0])
    return ensemble.RRFModel(tree, jax.tree_util.tree_map(np.asarray, params), np.zeros((L, 3), np.float32),
                             np.ones((L, 3), np.float32), np.zeros((L, 3), np.float32), np.ones(L, np.float32),
                             (("position", 3),), HID, 2.0)


@pytest.mark.parametrize("opt", ["adam", "lm"])
def test_resume_from_checkpoint_equals_uninterrupted(tmp_path, opt):
    Xs, Ys = _leaves()
    data = train.pad_leaves(Xs, Ys)
    p0 = _init(3, 4)
    keys = jax.random.split(jax.random.PRNGKey(1), 3)
    kw = dict(keys=keys, lr=1e-2, batch_size=32) if opt == "adam" else {}
    n, m = (30, 20) if opt == "adam" else (4, 4)
    init = train.adam_init if opt == "adam" else train.lm_init
    full = train.train_leaves(init(p0), data, n=n + m, **kw)
    half = train.train_leaves(init(p0), data, n=n, **kw)
    path = checkpoint.save_checkpoint(tmp_path / "ck.npz", _model_for(half.params, 3), scene_fingerprint="s",
                                      counters={"step": n}, train_state=half)
    ck = checkpoint.load_checkpoint(path, expected_fingerprint="s")
    assert type(ck.train_state) is type(half) and ck.meta["counters"]["step"] == n
    resumed = train.train_leaves(ck.train_state, data, n=m, **kw)
    _equal(resumed, full)


def test_tanh_saturation_huge_inputs_finite():
    p = mlp.init(jax.random.PRNGKey(0), 3, HID)
    x = jnp.array([[1e30, -1e30, 1e20], [3e38, 0.0, -3e38]], jnp.float32)
    assert np.all(np.isfinite(np.asarray(mlp.apply(p, x[:1]))))
    model = _model_for(jax.tree_util.tree_map(lambda a: a[None], p), 1)
    for f in (ensemble.predict_gather, ensemble.predict_grouped):
        assert np.all(np.isfinite(np.asarray(f(model, x))))


def test_reparametrize_gives_the_same_function():
    rng = np.random.default_rng(0)
    p = mlp.init(jax.random.PRNGKey(3), 4, (5, 3))
    x = rng.uniform(-1, 1, (20, 4)).astype(np.float32)
    gain, shift = rng.uniform(0.5, 2, 4).astype(np.float32), rng.normal(size=4).astype(np.float32)
    og, osh = np.float32(1.7), rng.normal(size=3).astype(np.float32)
    q = mlp.reparametrize(p, gain, shift, og, osh)
    np.testing.assert_allclose(np.asarray(mlp.apply(q, x)), np.asarray(mlp.apply(p, x * gain + shift)) * og + osh,
                               rtol=1e-5, atol=1e-5)
    assert mlp.num_params(19, (20, 10)) == 643 == mlp.flatten(mlp.init(jax.random.PRNGKey(0), 19))[0].size


def test_flax_forward_equals_numpy_and_vmap_equals_loop():
    """The Flax module against a hand-written float64 numpy forward pass of the same weights, and
    jax.vmap over stacked parameters against a Python loop over the leaves."""
    rng = np.random.default_rng(5)
    L, D, hidden = 4, 7, (20, 10)
    params = mlp.init_stacked(jax.random.split(jax.random.PRNGKey(2), L), D, hidden)
    params = jax.tree_util.tree_map(lambda a: a + 0.1 * rng.normal(size=a.shape).astype(np.float32), params)
    assert sorted(params["params"]) == ["Dense_0", "Dense_1", "Dense_2"]
    assert [tuple(W.shape) for W, _ in mlp.layers(params)] == [(L, 7, 20), (L, 20, 10), (L, 10, 3)]
    x = rng.uniform(-2, 2, (L, 50, D)).astype(np.float32)

    def numpy_forward(layer_arrays, x):
        h = np.asarray(x, np.float64)
        for i, (W, b) in enumerate(layer_arrays):
            h = h @ np.asarray(W, np.float64) + np.asarray(b, np.float64)
            if i < len(layer_arrays) - 1:
                h = np.tanh(h)
        return h

    loop = []
    for l in range(L):
        one = jax.tree_util.tree_map(lambda a: a[l], params)
        got = np.asarray(mlp.apply(one, x[l]))
        np.testing.assert_allclose(got, numpy_forward(mlp.layers(one), x[l]), rtol=1e-5, atol=1e-5)
        np.testing.assert_array_equal(got, np.asarray(mlp.MLP(hidden).apply(one, x[l])))
        loop.append(got)
    batched = np.asarray(jax.jit(jax.vmap(mlp.apply))(params, x))
    np.testing.assert_allclose(batched, np.stack(loop), rtol=1e-6, atol=1e-6)
    # Flax's own init (no per-layer keys) gives the same structure and zero biases
    own = mlp.MLP(hidden).init(jax.random.PRNGKey(0), x[0])
    assert jax.tree_util.tree_structure(own) == jax.tree_util.tree_structure(mlp.init(jax.random.PRNGKey(0), D, hidden))
    assert all(float(np.abs(b).max()) == 0.0 for _, b in mlp.layers(own))


def test_init_draws_the_pre_flax_keys():
    """Layer i's kernel is std * N(0, 1) from split(key, n_layers)[i]: the same seed gives the same
    networks as the models trained before the Flax module (golden metrics stay valid)."""
    key = jax.random.PRNGKey(9)
    sizes = mlp.layer_sizes(7, (20, 10))
    for k, (W, b), a, c in zip(jax.random.split(key, 3), mlp.layers(mlp.init(key, 7, (20, 10))), sizes[:-1], sizes[1:]):
        std = np.sqrt(2.0 / (a + c)).astype(np.float32)
        np.testing.assert_array_equal(np.asarray(W), np.asarray(std * jax.random.normal(k, (a, c), jnp.float32)))
        np.testing.assert_array_equal(np.asarray(b), np.zeros(c, np.float32))


def test_per_channel_weights_equal_to_per_sample_ones_give_the_same_loss_and_normal_equations():
    """W (C, 3) holding each sample's weight on every channel is the per-sample loss; a channel of weight
    0 drops out of the loss."""
    import jax

    from rrf.model import mlp, train

    rng = np.random.default_rng(0)
    X = rng.normal(size=(40, 5)).astype(np.float32)
    Y = rng.normal(size=(40, 3)).astype(np.float32)
    w = rng.uniform(0.1, 2.0, 40).astype(np.float32)
    p = mlp.init(jax.random.PRNGKey(0), 5, (6,))
    one = float(train.wmse(p, X, Y, w))
    per = float(train.wmse(p, X, Y, np.repeat(w[:, None], 3, 1)))
    assert per == pytest.approx(one, rel=1e-6)
    flat, unravel = mlp.flatten(p)
    a = train._normal_equations(flat, unravel, X, Y, w, 16)
    b = train._normal_equations(flat, unravel, X, Y, np.repeat(w[:, None], 3, 1), 16)
    for u, v in zip(a, b):
        np.testing.assert_allclose(np.asarray(u), np.asarray(v), rtol=1e-5, atol=1e-7)
    only_red = np.zeros((40, 3), np.float32)
    only_red[:, 0] = w
    r = np.asarray(mlp.apply(p, X)) - Y
    assert float(train.wmse(p, X, Y, only_red)) == pytest.approx(float(np.sum(w * r[:, 0] ** 2) / w.sum()), rel=1e-5)
    data = train.pad_leaves([X[:10], X[:7]], [Y[:10], Y[:7]], Ws=[w[:10], np.repeat(w[:7, None], 3, 1)])
    assert data.W.shape == (2, data.X.shape[1], 3)
    np.testing.assert_array_equal(data.W[0, :10], np.repeat(w[:10, None], 3, 1))
    assert np.all(data.W[0, 10:] == 0)
