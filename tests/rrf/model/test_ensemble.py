"""Whole-RRF prediction paths, several lights, adaptive partitioning, checkpoints (rrf/model/ensemble/,
rrf/model/checkpoint.py)."""
import json
import os

import jax
import numpy as np
import pytest

from rrf.model import checkpoint, ensemble, features, mlp, partition

ATT = (("position", 3), ("light", 3), ("normal", 3))


def _random_model(seed=0, depth=3, hidden=(6,), att=ATT):
    rng = np.random.default_rng(seed)
    tree = partition.uniform_tree([-1, -1, -1], [1, 1, 1], depth)
    L, D = tree.num_leaves, features.total_width(att)
    params = mlp.init_stacked(jax.random.split(jax.random.PRNGKey(seed), L), D, hidden)
    params = jax.tree_util.tree_map(lambda a: np.asarray(a) + 0.1 * rng.normal(size=a.shape).astype(np.float32), params)
    f = lambda *s: rng.uniform(*s).astype(np.float32)  # noqa: E731
    return ensemble.RRFModel(tree, params, f(-0.5, 0.5, (L, D)), f(0.5, 2.0, (L, D)), f(0, 1, (L, 3)),
                             f(0.5, 1.5, (L,)), tuple(att), hidden, 2.0)


def _points(n, seed=1):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.2, 1.2, (n, 9)).astype(np.float32)
    X[: n // 2, :3] = rng.uniform(0.1, 0.3, (n // 2, 3))  # crowd one leaf: several tiles
    return X


def test_grouped_equals_gather():
    m = _random_model()
    X = _points(700)
    ref = np.asarray(ensemble.predict_gather(m, X))
    for tile in (None, 32):
        np.testing.assert_allclose(np.asarray(ensemble.predict_grouped(m, X, tile=tile)), ref, rtol=1e-5, atol=1e-5)
    # numpy reference for a few samples
    leaf = partition.lookup_bruteforce(m.tree, X[:5, :3])
    for i, l in enumerate(leaf):
        h = np.clip((X[i] - m.in_center[l]) * m.in_scale[l], -2, 2)
        (W0, b0), (W1, b1) = [(W[l], b[l]) for W, b in mlp.layers(m.params)]
        y = (np.tanh(h @ W0 + b0) @ W1 + b1) * m.out_scale[l] + m.out_mean[l]
        np.testing.assert_allclose(ref[i], y, rtol=1e-5, atol=1e-5)
    assert m.num_params == 8 * mlp.num_params(9, (6,))
    assert m.model_bytes == 4 * (m.num_params + 8 * (9 + 9 + 3 + 1)) + m.tree.nbytes()


def test_several_lights_equal_sum_of_single_lights():
    m = _random_model(2)
    X = _points(300, 3)
    Xwo = np.delete(X, [3, 4, 5], axis=1)
    P = np.array([[0.2, 0.9, -0.3], [-0.5, 0.1, 0.4], [0.0, -0.7, 0.8]], np.float32)
    C = np.array([[1.0, 0.5, 0.2], [0.3, 0.3, 1.0], [2.0, 2.0, 2.0]], np.float32)
    got = np.asarray(ensemble.predict_lights(m, Xwo, P, C))
    single = sum(np.asarray(ensemble.predict_lights(m, Xwo, P[k:k + 1], C[k:k + 1])) for k in range(3))
    np.testing.assert_allclose(got, single, rtol=1e-5, atol=1e-5)
    direct = sum(C[k] * np.asarray(ensemble.predict_gather(m, np.concatenate(
        [Xwo[:, :3], np.tile(P[k], (300, 1)), Xwo[:, 3:]], 1))) for k in range(3))
    np.testing.assert_allclose(got, direct, rtol=1e-5, atol=1e-5)


ATT_TO_LIGHT = (("position", 3), ("light", 3), ("to_light", 4), ("normal", 3))


def test_to_light_columns_derived_per_light_in_the_kernel():
    """A model with the derived to_light inputs: the renderer's path (X without the light block, the
    kernel inserting light k and deriving to_light from the positions) against complete rows built on
    the host (features.assemble) through the plain gather, for each of three lights; and the host
    columns against their definition (unit direction toward the light, log distance) in float64."""
    m = _random_model(4, att=ATT_TO_LIGHT)
    X = _points(300, 5)
    pos, nrm = X[:, :3], X[:, 6:9]
    P = np.array([[0.2, 0.9, -0.3], [-0.5, 0.1, 0.4], [0.0, -0.7, 0.8]], np.float32)
    C = np.array([[1.0, 0.5, 0.2], [0.3, 0.3, 1.0], [2.0, 2.0, 2.0]], np.float32)
    Xwo = features.assemble({"position": pos, "normal": nrm}, features.without(ATT_TO_LIGHT, "light"))
    assert Xwo.shape == (300, 6)
    got = np.asarray(ensemble.predict_lights(m, Xwo, P, C))
    want = np.zeros((300, 3))
    for k in range(3):
        full = features.assemble({"position": pos, "light": np.tile(P[k], (300, 1)), "normal": nrm}, ATT_TO_LIGHT)
        d = P[k].astype(np.float64) - pos.astype(np.float64)
        r = np.linalg.norm(d, axis=1, keepdims=True)
        np.testing.assert_allclose(full[:, 6:10], np.concatenate([d / r, np.log(r)], 1), rtol=1e-5, atol=1e-6)
        want += C[k] * np.asarray(ensemble.predict_gather(m, full))
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match="to_light.*derived"):
        features.as_attributes([("position", 3), ("to_light", 4), ("normal", 3)])


def test_to_light_follows_the_light_in_the_chosen_attributes():
    rng = np.random.default_rng(0)
    arrays = {"position": rng.normal(size=(50, 3)), "light": rng.normal(size=(50, 3)),
              "normal": rng.normal(size=(50, 3)), "diffuse": rng.uniform(size=(50, 3))}
    assert [n for n, _ in features.select_attributes(arrays)] == ["position", "light", "to_light", "normal", "diffuse"]
    assert "to_light" not in dict(features.select_attributes(arrays, to_light=False))
    fixed = dict(arrays, light=np.tile([[0.0, 1.0, 0.0]], (50, 1)))  # a fixed light: neither is an input
    assert [n for n, _ in features.select_attributes(fixed)] == ["position", "normal", "diffuse"]


def _step_data(n, seed):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    nrm = np.tile(np.array([[0, 1, 0]], np.float32), (n, 1))
    y = np.where(pos[:, :1] > 0, 1.0 + 0.3 * np.sin(3 * pos[:, 1:2]), 0.5 - 0.1 * pos[:, 1:2])
    return np.concatenate([pos, nrm], 1), np.concatenate([y, 0.8 * y, 0.5 * y], 1).astype(np.float32)


STEP_KW = dict(hidden=(6,), optimizer="lm", error_threshold=0.03, lm_iterations=40, min_samples=40,
               bounds=([-1, -1, -1], [1, 1, 1]), progress=False, return_report=True)


@pytest.fixture(scope="module")
def step_fit():
    X, Y = _step_data(1500, 0)
    Xv, Yv = _step_data(500, 1)
    att = (("position", 3), ("normal", 3))
    saved = {}

    def on_round(model, info):
        saved.setdefault(info["round"], model)

    one, rep1 = ensemble.fit_rrf(X, Y, Xv, Yv, att, max_leaves=1, **STEP_KW)
    many, rep = ensemble.fit_rrf(X, Y, Xv, Yv, att, max_leaves=16, on_round=on_round, **STEP_KW)
    return dict(data=(X, Y, Xv, Yv, att), one=(one, rep1), many=(many, rep), saved=saved)


def _rel_l2_per_leaf(model, X, Y):
    """(rel_l2, count) per leaf: gather prediction, brute-force leaf lookup, numpy sums."""
    pred = np.asarray(ensemble.predict_gather(model, X), np.float64)
    leaf = partition.lookup_bruteforce(model.tree, X[:, :3])
    L = model.num_leaves
    num = np.array([np.sum((pred[leaf == l] - Y[leaf == l]) ** 2) for l in range(L)])
    den = np.array([np.sum(np.asarray(Y[leaf == l], np.float64) ** 2) for l in range(L)])
    count = np.array([np.sum(leaf == l) for l in range(L)])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, np.sqrt(num / den), np.nan), count


def _leaves_to_split(model, X, Y, Xv, Yv, *, threshold, max_leaves, min_samples, max_depth=10, overlap=0.1,
                     min_val_samples=16):
    """Reference split rule: leaves whose error (validation rel_l2 with >= min_val_samples samples,
    else training rel_l2) exceeds the threshold, worst first, within depth and leaf budget, whose
    two children each hold >= min_samples training samples in their expanded boxes."""
    ev, cv = _rel_l2_per_leaf(model, Xv, Yv)
    et, _ = _rel_l2_per_leaf(model, X, Y)
    err = np.nan_to_num(np.where(cv >= min_val_samples, ev, et), nan=0.0)
    rlo, rhi = np.asarray(model.tree.lo[0], np.float64), np.asarray(model.tree.hi[0], np.float64)
    pad = 1e-6 * np.max(rhi - rlo) + 1e-12
    depth = model.tree.leaf_depths()
    chosen = []
    for l in sorted(np.flatnonzero(err > threshold), key=lambda l: -err[l]):
        if depth[l] >= max_depth or model.num_leaves + len(chosen) >= max_leaves:
            continue
        counts = []
        for lo, hi in partition.child_boxes(model.tree, int(l)):
            g = overlap * (hi - lo) + pad
            counts.append(np.sum(np.all((X[:, :3] >= lo - g) & (X[:, :3] <= hi + g), axis=1)))
        if min(counts) >= min_samples:
            chosen.append(int(l))
    return sorted(chosen)


def _split_leaves(before, after):
    """Leaves of tree ``before`` that are no leaves of tree ``after`` (split in between)."""
    lo, hi = after.leaf_boxes()
    kept = {(tuple(a), tuple(b)) for a, b in zip(np.asarray(lo).tolist(), np.asarray(hi).tolist())}
    blo, bhi = before.leaf_boxes()
    return [l for l in range(before.num_leaves) if (tuple(blo[l].tolist()), tuple(bhi[l].tolist())) not in kept]


def _check_split_rounds(saved, data, *, max_leaves, min_samples, threshold=0.03) -> int:
    """Each saved round's model (before its splits) against the next round's tree; returns the
    number of rounds where the reference split fewer leaves than an unlimited rule would."""
    X, Y, Xv, Yv, _ = data
    assert len(saved) >= 2 and sorted(saved) == list(range(len(saved)))
    limited = 0
    for r in range(len(saved)):
        expected = _leaves_to_split(saved[r], X, Y, Xv, Yv, threshold=threshold, max_leaves=max_leaves,
                                    min_samples=min_samples)
        after = saved[r + 1].tree if r + 1 < len(saved) else saved[r].tree
        assert _split_leaves(saved[r].tree, after) == expected, f"round {r}"
        unlimited = _leaves_to_split(saved[r], X, Y, Xv, Yv, threshold=threshold, max_leaves=10**6, min_samples=0)
        limited += len(unlimited) > len(expected)
    return limited


@pytest.mark.parametrize("max_leaves, min_samples", [(3, 40), (16, 400)])
def test_split_rule_limits(step_fit, max_leaves, min_samples):
    """The leaf budget and the children's sample minimum stop splits exactly where the reference says."""
    X, Y, Xv, Yv, att = step_fit["data"]
    saved = {}
    kw = {**STEP_KW, "min_samples": min_samples}
    ensemble.fit_rrf(X, Y, Xv, Yv, att, max_leaves=max_leaves, on_round=lambda m, i: saved.setdefault(i["round"], m),
                     **kw)
    assert _check_split_rounds(saved, step_fit["data"], max_leaves=max_leaves, min_samples=min_samples) >= 1


def test_adaptive_partitioning_splits_a_discontinuity(step_fit):
    one, rep1 = step_fit["one"]
    many, rep = step_fit["many"]
    assert one.num_leaves == 1 and not rep1["passed"] and rep1["leaf"]["err"][0] > 0.03
    assert many.num_leaves >= 2 and rep["passed"] and np.all(rep["leaf"]["err"] <= 0.03)
    assert rep["val_rel_l2"] < rep1["val_rel_l2"]
    # every round split exactly the leaves the stopping rule names, given independently measured errors
    saved = step_fit["saved"]
    _check_split_rounds(saved, step_fit["data"], max_leaves=16, min_samples=40)
    assert saved[len(saved) - 1].num_leaves == many.num_leaves
    assert many.num_params == many.num_leaves * mlp.num_params(6, (6,))
    X, Y, Xv, Yv, att = step_fit["data"]
    np.testing.assert_allclose(np.asarray(ensemble.predict_grouped(many, Xv)),
                               np.asarray(ensemble.predict_gather(many, Xv)), rtol=1e-5, atol=1e-5)


def test_fit_resumes_from_round_checkpoint(step_fit, tmp_path):
    X, Y, Xv, Yv, att = step_fit["data"]
    many, _ = step_fit["many"]
    path = checkpoint.save_checkpoint(tmp_path / "round0.npz", step_fit["saved"][0], scene_name="step",
                                      scene_fingerprint="fp", counters={"round": 0})
    ck = checkpoint.load_checkpoint(path, expected_fingerprint="fp")
    resumed, _ = ensemble.fit_rrf(X, Y, Xv, Yv, att, max_leaves=16, init_model=ck.model, **STEP_KW)
    assert resumed.num_leaves == many.num_leaves
    for a, b in zip(jax.tree_util.tree_leaves(resumed), jax.tree_util.tree_leaves(many)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_checkpoint_roundtrip_and_errors(tmp_path):
    m = _random_model(4)
    p = checkpoint.save_checkpoint(tmp_path / "sub" / "m.npz", m, scene_name="cbox", scene_fingerprint="abc123",
                                   config={"lr": 1e-2, "hidden": [6]}, counters={"iterations": 7})
    assert sorted(os.listdir(tmp_path / "sub")) == ["m.npz"]  # no temp file left behind
    ck = checkpoint.load_checkpoint(p, expected_fingerprint="abc123")
    assert ck.meta["scene_name"] == "cbox" and ck.meta["config"]["lr"] == 1e-2 and ck.train_state is None
    assert ck.model.attributes == m.attributes and ck.model.hidden == m.hidden and ck.model.tree.depth == m.tree.depth
    for a, b in zip(jax.tree_util.tree_leaves(ck.model), jax.tree_util.tree_leaves(m)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    with pytest.raises(ValueError, match="fingerprint") as e:
        checkpoint.load_checkpoint(p, expected_fingerprint="other")
    assert "\n" not in str(e.value)
    raw = p.read_bytes()
    bad = tmp_path / "bad.npz"
    bad.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="corrupt") as e:
        checkpoint.load_checkpoint(bad)
    assert "\n" not in str(e.value)
    bad.write_bytes(b"not a checkpoint at all")
    with pytest.raises(ValueError, match="corrupt"):
        checkpoint.load_checkpoint(bad)
    with pytest.raises(ValueError, match="not found"):
        checkpoint.load_checkpoint(tmp_path / "missing.npz")
    # structurally wrong: metadata promises a deeper network than stored
    with np.load(p) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(arrays["__meta__"].tobytes())
    meta["hidden"] = [6, 4]
    arrays["__meta__"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    with open(bad, "wb") as fh:
        np.savez(fh, **arrays)
    with pytest.raises(ValueError, match="corrupt"):
        checkpoint.load_checkpoint(bad)


def test_adam_fit_deterministic_and_size_growth(step_fit):
    X, Y, Xv, Yv, att = step_fit["data"]
    kw = dict(optimizer="adam", adam_steps=60, adam_batch=64, max_leaves=1, min_samples=40,
              error_threshold=0.03, progress=False, seed=3)
    a = ensemble.fit_rrf(X, Y, Xv, Yv, att, hidden=(4,), **kw)
    b = ensemble.fit_rrf(X, Y, Xv, Yv, att, hidden=(4,), **kw)
    for u, v in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_array_equal(np.asarray(u), np.asarray(v))
    assert np.all(np.isfinite(np.asarray(ensemble.predict_grouped(a, Xv))))
    # network size follows the target: (1,) cannot reach it on one leaf, the next size is tried
    m, rep = ensemble.fit_rrf(X, Y, Xv, Yv, att, hidden=[(6,), (1,)], max_leaves=1, optimizer="lm",
                              lm_iterations=40, error_threshold=0.08, progress=False, return_report=True)
    assert rep["candidates"] == [[1], [6]] and m.hidden == (6,) and rep["passed"]


def _wide_range_data(n, seed, noise=0.0):
    """Radiance over two decades inside one box (0.02 .. ~4), optionally with relative noise."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    nrm = np.tile(np.array([[0, 1, 0]], np.float32), (n, 1))
    y = 0.02 + 0.5 * (1 + pos[:, :1]) ** 3 * (1 + 0.2 * np.sin(2 * pos[:, 1:2]))
    y = y * (1 + noise * rng.normal(size=y.shape))
    return np.concatenate([pos, nrm], 1), np.concatenate([y, 0.8 * y, 0.5 * y], 1).astype(np.float32)


REL_KW = dict(hidden=(6,), optimizer="adam", adam_steps=400, error_threshold=1e-4, max_leaves=2, min_samples=40,
              bounds=([-1, -1, -1], [1, 1, 1]), progress=False, return_report=True)


@pytest.mark.parametrize("channels", [False, True])
def test_relative_floor_weights_come_from_the_start_network(monkeypatch, channels):
    """The children's sample weights equal 1 / (s^2 + (floor * mean s)^2), normalised to mean 1, with s the
    luminance the parent model (after round 0) predicts at each child's samples; with relative_channels
    they are (n, 3), s per channel (at least RELATIVE_CHANNEL_MIN of the luminance) and the mean over
    samples; the root trains unweighted."""
    from rrf.model import train

    X, Y = _wide_range_data(1200, 0)
    Xv, Yv = _wide_range_data(400, 1)
    att = (("position", 3), ("normal", 3))
    seen, rounds = [], {}
    real = train.adam_train

    def spy(state, data, keys, **kw):  # each trained leaf's weights over its real samples
        seen.append([np.asarray(data.W[j, :n]) for j, n in enumerate(np.asarray(data.count)) if n])
        return real(state, data, keys, **kw)

    monkeypatch.setattr(train, "adam_train", spy)
    ensemble.fit_rrf(X, Y, Xv, Yv, att, relative_floor=0.3, relative_channels=channels,
                     on_round=lambda m, i: rounds.setdefault(i["round"], m), **REL_KW)
    assert len(seen) == 2 and np.all(seen[0][0] == 1.0)
    root, two = rounds[0], rounds[1]
    llo, lhi = two.tree.leaf_boxes()
    for l, w in enumerate(seen[1][:2]):
        elo, ehi = partition.expand_boxes(llo[l], lhi[l], 0.1, 2e-6)
        inside = X[partition.in_box(X[:, :3], elo, ehi)]
        s = np.maximum(np.asarray(ensemble.predict_gather(root, inside), np.float64), 0)
        if channels:
            s = np.maximum(s, ensemble.RELATIVE_CHANNEL_MIN * s.mean(-1, keepdims=True))
        else:
            s = s.mean(-1)
        ref = 1 / (s ** 2 + (0.3 * s.mean(0)) ** 2)
        assert w.shape == s.shape
        np.testing.assert_allclose(w, ref / ref.mean(), rtol=2e-3)


def test_relative_floor_lowers_the_relative_error_of_dim_samples():
    """Two decades of radiance with 5 % relative noise: weighting by the start's luminance lowers the
    held-out relative error where the radiance is dim, against the plain MSE fit of the same budget."""
    X, Y = _wide_range_data(3000, 2, noise=0.05)
    Xv, Yv = _wide_range_data(800, 3, noise=0.05)
    Xt, Yt = _wide_range_data(2000, 4)
    att = (("position", 3), ("normal", 3))
    dim = Yt[:, 0] < 0.2
    err = {}
    for f in (0.0, 0.3):
        m, _ = ensemble.fit_rrf(X, Y, Xv, Yv, att, relative_floor=f, **REL_KW)
        p = np.asarray(ensemble.predict_gather(m, Xt))
        err[f] = float(np.mean(np.abs(p[dim] - Yt[dim]) / Yt[dim]))
    assert dim.mean() > 0.2 and err[0.3] < 0.7 * err[0.0], err


def _saturated_data(n, seed, noise=0.0):
    """A saturated red surface: red ~1, green and blue 2-4 % of it, each with its own variation."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    nrm = np.tile(np.array([[0, 1, 0]], np.float32), (n, 1))
    r = 1.0 + 0.5 * np.sin(1.5 * pos[:, 0])
    g = 0.03 * (1 + 0.6 * np.cos(2.5 * pos[:, 1]))
    b = 0.02 * (1 + 0.6 * np.sin(2.0 * pos[:, 2] + 1))
    y = np.stack([r, g, b], 1)
    y = y * (1 + noise * rng.normal(size=y.shape))
    return np.concatenate([pos, nrm], 1), y.astype(np.float32)


def test_relative_channels_lower_the_dim_channels_relative_error():
    """On a saturated colour the luminance weight leaves the dim channels' relative error (the hue) to
    chance; weighing each channel by its own prediction lowers the worst channel's, at the same budget."""
    X, Y = _saturated_data(3000, 2, noise=0.02)
    Xv, Yv = _saturated_data(800, 3, noise=0.02)
    Xt, Yt = _saturated_data(2000, 4)
    att = (("position", 3), ("normal", 3))
    err = {}
    for chan in (False, True):
        m, _ = ensemble.fit_rrf(X, Y, Xv, Yv, att, relative_floor=0.3, relative_channels=chan, **REL_KW)
        p = np.asarray(ensemble.predict_gather(m, Xt))
        err[chan] = np.mean(np.abs(p - Yt) / Yt, axis=0)  # per channel
    assert err[True].max() < 0.6 * err[False].max(), err
    assert err[True][0] < 0.05, err  # the bright channel stays accurate


def test_relative_channels_with_a_black_channel_keep_the_others_accurate():
    """An albedo of 0 in one channel: its exact zeros do not take over the weights (each channel counts as
    at least RELATIVE_CHANNEL_MIN of the luminance); the lit channels stay accurate and it stays ~0."""
    X, Y = _saturated_data(3000, 2, noise=0.02)
    Xv, Yv = _saturated_data(800, 3, noise=0.02)
    Xt, Yt = _saturated_data(2000, 4)
    for a in (Y, Yv, Yt):
        a[:, 2] = 0
    att = (("position", 3), ("normal", 3))
    err = {}
    for chan in (False, True):
        m, _ = ensemble.fit_rrf(X, Y, Xv, Yv, att, relative_floor=0.3, relative_channels=chan, **REL_KW)
        p = np.asarray(ensemble.predict_gather(m, Xt))
        err[chan] = np.mean(np.abs(p[:, :2] - Yt[:, :2]) / Yt[:, :2], axis=0)
        assert np.abs(p[:, 2]).mean() < 1e-3 * Yt[:, 0].mean(), chan
    # without the floor the zeros took over: red 0.003 -> 0.016, green 0.19 -> 0.34; with it 0.011, 0.017
    assert err[True][0] < 0.03 and err[True][1] < 0.5 * err[False][1], err
