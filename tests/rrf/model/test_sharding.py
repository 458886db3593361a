"""Leaf-sharded training (rrf/sharding.py) against single-device training.

The two-device checks run in a subprocess with ``XLA_FLAGS=--xla_force_host_platform_device_count=2``
(the flag must be set before JAX starts); the helpers are checked in this process on one device.
"""
import json
import os
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

from rrf.model import mlp, sharding, train
from tests.paths import REPO

ROOT = REPO

TWO_DEVICES = textwrap.dedent(
    """
    import json
    import jax, jax.numpy as jnp, numpy as np
    from jax.sharding import PartitionSpec as P
    from rrf.model import ensemble, mlp, sharding, train

    assert jax.device_count() == 2, jax.devices()
    out = {}
    def maxdiff(a, b):
        la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
        assert len(la) == len(lb)
        return max(float(np.max(np.abs(np.asarray(x, np.float64) - np.asarray(y, np.float64)))) for x, y in zip(la, lb))

    rng = np.random.default_rng(0)
    D = 5
    Xs = [rng.normal(size=(n, D)).astype(np.float32) for n in (40, 64, 23)]  # 3 leaves: padded to 4
    Ys = [np.tanh(1.5 * x[:, :3]).astype(np.float32) for x in Xs]
    data = train.pad_leaves(Xs, Ys)
    p0 = mlp.init_stacked(jax.random.split(jax.random.PRNGKey(0), 3), D, (6, 3))
    keys = jax.random.split(jax.random.PRNGKey(1), 3)

    # the placement: leaf axis split over both devices
    mesh = sharding.leaf_mesh()
    Xp = sharding.shard(sharding.pad_data(data, 4).X, mesh)
    out["spec"] = str(Xp.sharding.spec)
    out["shards"] = sorted([list(s.data.shape) for s in Xp.addressable_shards])
    out["shard_devices"] = sorted(int(s.device.id) for s in Xp.addressable_shards)

    a = train.adam_train(train.adam_init(p0), data, keys, steps=40, lr=1e-2)
    b = sharding.adam_train(train.adam_init(p0), data, keys, steps=40, lr=1e-2, devices=2)
    out["adam_diff"] = maxdiff(a.params, b.params)
    out["adam_steps"] = np.asarray(b.step).tolist()

    a = train.lm_train(train.lm_init(p0), data, iterations=6)
    b = sharding.lm_train(train.lm_init(p0), data, iterations=6, devices=2)
    out["lm_diff"] = maxdiff(a.params, b.params)
    out["lm_loss"] = [np.asarray(a.loss).tolist(), np.asarray(b.loss).tolist()]
    out["lm_iters"] = [np.asarray(a.iters).tolist(), np.asarray(b.iters).tolist()]
    s = sharding.train_leaves(train.lm_init(p0), data, n=6, devices=2)
    out["train_leaves_diff"] = maxdiff(s.params, b.params)

    # the whole adaptive fit, one device vs both
    n = 800
    pos = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    X = np.concatenate([pos, np.tile(np.float32([[0, 1, 0]]), (n, 1))], 1)
    y = np.where(pos[:, :1] > 0, 1.0 + 0.3 * np.sin(3 * pos[:, 1:2]), 0.5 - 0.1 * pos[:, 1:2])
    Y = np.concatenate([y, 0.8 * y, 0.5 * y], 1).astype(np.float32)
    kw = dict(hidden=(5,), error_threshold=0.02, max_leaves=2, max_depth=1, min_samples=40, bounds=([-1] * 3, [1] * 3),
              progress=False, return_report=True, optimizer="adam", adam_steps=30)
    att = (("position", 3), ("normal", 3))
    m1, r1 = ensemble.fit_rrf(X[:600], Y[:600], X[600:], Y[600:], att, **kw)
    m2, r2 = ensemble.fit_rrf(X[:600], Y[:600], X[600:], Y[600:], att, devices=2, **kw)
    out["fit_leaves"] = [m1.num_leaves, m2.num_leaves]
    out["fit_diff"] = maxdiff(m1.params, m2.params)
    out["fit_val"] = [r1["val_rel_l2"], r2["val_rel_l2"]]
    print("RESULT " + json.dumps(out))
    """
)


@pytest.fixture(scope="module")
def two_devices():
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    proc = subprocess.run([sys.executable, "-c", TWO_DEVICES], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


def test_leaves_split_over_two_devices(two_devices):
    r = two_devices
    assert r["spec"] == str(jax.sharding.PartitionSpec("leaves"))
    assert r["shard_devices"] == [0, 1]
    assert r["shards"] == [[2, 64, 5], [2, 64, 5]]  # 3 leaves padded to 4, two per device


def test_sharded_adam_matches_single_device(two_devices):
    assert two_devices["adam_diff"] < 1e-5
    assert two_devices["adam_steps"] == [40, 40, 40]  # padding cut off


def test_sharded_lm_matches_single_device(two_devices):
    r = two_devices
    assert r["lm_diff"] < 1e-5
    np.testing.assert_allclose(r["lm_loss"][1], r["lm_loss"][0], rtol=1e-5)
    assert r["lm_iters"][0] == r["lm_iters"][1]
    assert r["train_leaves_diff"] == 0.0


def test_sharded_fit_rrf_matches_single_device(two_devices):
    r = two_devices
    assert r["fit_leaves"][0] == r["fit_leaves"][1] > 1
    assert r["fit_diff"] < 1e-4
    assert abs(r["fit_val"][0] - r["fit_val"][1]) < 1e-5


def test_padding_helpers():
    assert [sharding.padded_count(n, 2) for n in (1, 2, 3, 4)] == [2, 2, 4, 4]
    assert sharding.padded_count(5, 3) == 6
    data = train.pad_leaves([np.ones((3, 2), np.float32)], [np.ones((3, 3), np.float32)])
    p = sharding.pad_data(data, 3)
    assert p.X.shape[0] == 3 and float(np.asarray(p.W)[1:].sum()) == 0.0 and np.asarray(p.count).tolist() == [3, 0, 0]
    params = mlp.init_stacked(jax.random.split(jax.random.PRNGKey(0), 1), 2, (3,))
    pp = sharding.pad_leaves(params, 3)
    np.testing.assert_array_equal(np.asarray(mlp.layers(pp)[0][0][2]), np.asarray(mlp.layers(params)[0][0][0]))
    with pytest.raises(ValueError):
        sharding.pad_leaves(pp, 2)


def test_device_errors():
    rng = np.random.default_rng(3)
    Xs = [rng.normal(size=(n, 4)).astype(np.float32) for n in (20, 30)]
    data = train.pad_leaves(Xs, [np.tanh(x[:, :3]) for x in Xs])
    p0 = mlp.init_stacked(jax.random.split(jax.random.PRNGKey(0), 2), 4, (4,))
    assert sharding.adam_train(train.adam_init(p0), data, None, steps=0, devices=1).params is p0
    with pytest.raises(ValueError, match="JAX device"):
        sharding.resolve_devices(jax.device_count() + 1)
    with pytest.raises(ValueError):
        sharding.resolve_devices([])
    with pytest.raises(ValueError, match="leaf_loop"):
        sharding.lm_train(train.lm_init(p0), data, iterations=1, devices=1, leaf_loop="pmap")
