"""Training the per-leaf networks sharded over devices along the leaf (partition) axis.

The leaves of an RRF are independent least-squares problems: ``rrf.model.train`` runs them together by
``jax.vmap`` over a leading leaf axis. Here the same vmapped steps run under ``jax.shard_map`` on a
one-axis mesh ``Mesh(devices, ("leaves",))``: every array of the state and data is placed with
``NamedSharding(mesh, PartitionSpec("leaves"))``, so each device trains its own block of leaves with
no communication (Levenberg-Marquardt's per-leaf while loops run independently on each device).
The leaf count is padded to a multiple of the device count with empty leaves (all sample weights 0,
parameters copied from leaf 0); padded leaves take zero steps' worth of change and are cut off again.

On several CPU devices each device runs its Levenberg-Marquardt leaves one after another
(``lax.map``) instead of batched: see :func:`lm_train` for the thread-pool deadlock this avoids.

Per leaf the arithmetic is the single-device arithmetic, so results agree with
``rrf.model.train.adam_train`` / ``lm_train`` to float32 rounding (tests/rrf/model/test_sharding.py checks this on
2 simulated CPU devices, ``XLA_FLAGS=--xla_force_host_platform_device_count=2``).

Several CPU "devices" on one host only help when the host has cores to spare; the point is one
code path for a machine with several accelerators (``devices=None`` takes all of ``jax.devices()``).
"""
from __future__ import annotations

from functools import lru_cache, partial

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from rrf.model import train

AXIS = "leaves"


def resolve_devices(devices=None) -> tuple:
    """Devices from None (all of jax.devices()), an int n (the first n) or a sequence of devices."""
    all_devs = jax.devices()
    if devices is None:
        return tuple(all_devs)
    if isinstance(devices, (int, np.integer)):
        n = int(devices)
        if n < 1 or n > len(all_devs):
            raise ValueError(f"devices={n}: this process has {len(all_devs)} JAX device(s) "
                             f"(more CPU devices: XLA_FLAGS=--xla_force_host_platform_device_count=N)")
        return tuple(all_devs[:n])
    devs = tuple(devices)
    if not devs:
        raise ValueError("devices must not be empty")
    return devs


def leaf_mesh(devices=None) -> Mesh:
    """A one-axis mesh named ``leaves`` over the devices."""
    return Mesh(np.array(resolve_devices(devices), dtype=object), (AXIS,))


def padded_count(num_leaves: int, num_devices: int) -> int:
    """Smallest multiple of ``num_devices`` >= num_leaves."""
    return int(-(-int(num_leaves) // int(num_devices)) * int(num_devices))


def _pad_rows(a, n: int, mode: str):
    """Append n rows along axis 0: copies of row 0 (``edge``) or zeros."""
    if n == 0:
        return a
    a = jnp.asarray(a)
    if mode == "zeros":
        extra = jnp.zeros((n,) + a.shape[1:], a.dtype)
    else:
        extra = jnp.broadcast_to(a[:1], (n,) + a.shape[1:])
    return jnp.concatenate([a, extra], axis=0)


def pad_leaves(tree, num_leaves: int, mode: str = "edge"):
    """Pad every array of a stacked pytree (leading leaf axis) to ``num_leaves`` rows."""
    def f(a):
        L = int(np.shape(a)[0])
        if num_leaves < L:
            raise ValueError(f"cannot pad {L} leaves down to {num_leaves}")
        return _pad_rows(a, num_leaves - L, mode)

    return jax.tree_util.tree_map(f, tree)


def pad_data(data: train.LeafData, num_leaves: int) -> train.LeafData:
    """Empty leaves (weight 0, count 0) appended to padded leaf data."""
    return train.LeafData(*(pad_leaves(a, num_leaves, "zeros") for a in data))


def unpad(tree, num_leaves: int):
    return jax.tree_util.tree_map(lambda a: a[:num_leaves], tree)


def shard(tree, mesh: Mesh):
    """Place every array of a stacked pytree on the mesh, split along its leading (leaf) axis."""
    s = NamedSharding(mesh, P(AXIS))
    return jax.tree_util.tree_map(lambda a: jax.device_put(a, s), tree)


def _num_leaves(tree) -> int:
    return int(np.shape(jax.tree_util.tree_leaves(tree)[0])[0])


# ------------------------------------------------------------------------------------------ Adam
@lru_cache(maxsize=None)
def _adam_fn(mesh: Mesh, batch):
    one = partial(train._adam_one, batch=batch)
    many = jax.vmap(one, in_axes=(0, 0, 0, 0, 0, 0, 0, 0, None, None))
    f = jax.shard_map(many, mesh=mesh, in_specs=(P(AXIS),) * 8 + (P(), P()), out_specs=P(AXIS), check_vma=False)
    return jax.jit(f)


def adam_train(state: train.AdamState, data: train.LeafData, keys, *, steps: int, lr: float = 1e-2,
               batch_size: int | None = None, devices=None) -> train.AdamState:
    """``rrf.model.train.adam_train`` with the leaves sharded over ``devices`` (see the module doc)."""
    if steps <= 0:
        return state
    mesh = leaf_mesh(devices)
    L = _num_leaves(state.params)
    Lp = padded_count(L, mesh.size)
    params, opt, step = pad_leaves((state.params, state.opt_state, state.step), Lp)
    d = pad_data(data._replace(count=np.asarray(data.count, np.int32)), Lp)
    k = pad_leaves(jnp.asarray(keys), Lp)
    args = shard((params, opt, step, d.X, d.Y, d.W, d.count, k), mesh)
    fn = _adam_fn(mesh, None if batch_size is None else int(batch_size))
    p, o, st = fn(*args, jnp.float32(lr), jnp.int32(steps))
    return train.AdamState(*unpad((p, o, st), L))


# --------------------------------------------------------------------------- Levenberg-Marquardt
@lru_cache(maxsize=None)
def _lm_fn(mesh: Mesh, chunk: int, hist_len: int, leaf_loop: str):
    one = partial(train._lm_one, chunk=chunk, hist_len=hist_len)
    if leaf_loop == "vmap":
        many = jax.vmap(one, in_axes=(0, 0, 0, 0, 0, 0, 0, 0, None, None))
    else:  # one leaf after another on each device: unbatched Cholesky (see lm_train)
        def many(*args):
            *leaf_args, hyp, n_iter = args
            return jax.lax.map(lambda a: one(*a, hyp, n_iter), tuple(leaf_args))
    f = jax.shard_map(many, mesh=mesh, in_specs=(P(AXIS),) * 8 + (P(), P()), out_specs=P(AXIS), check_vma=False)
    return jax.jit(f)


def lm_train(state: train.LMState, data: train.LeafData, *, iterations: int,
             settings: train.LMSettings = train.LMSettings(), chunk: int | None = None,
             return_history: bool = False, devices=None, leaf_loop: str | None = None):
    """``rrf.model.train.lm_train`` with the leaves sharded over ``devices``.

    The default Jacobian chunk is the single-device one (``train.lm_chunk`` of the unpadded leaf
    count), so both paths sum the normal equations in the same order.

    ``leaf_loop``: how a device runs its block of leaves, ``vmap`` (batched, as rrf.model.train) or
    ``map`` (``lax.map``, one leaf after another). Default: ``map`` when the devices are CPUs and
    more than one, else ``vmap``. Reason: a batched Cholesky on CPU (jaxlib 0.10) splits its batch
    over the host's intra-op thread pool and waits for it; with several CPU
    devices executing at once and no more pool threads than devices (a 2-core host with
    ``--xla_force_host_platform_device_count=2``), every pool thread waits inside such a call and
    the program deadlocks. Unbatched Cholesky calls do not use the pool.
    """
    L, C = np.shape(data.W)[:2]
    if chunk is None:
        Pn = int(sum(np.prod(a.shape[1:]) for a in jax.tree_util.tree_leaves(state.params)))
        chunk = train.lm_chunk(L, C, Pn)
    if iterations <= 0:
        return (state, jnp.full((L, 0), jnp.nan)) if return_history else state
    mesh = leaf_mesh(devices)
    Lp = padded_count(L, mesh.size)
    st = pad_leaves(tuple(state), Lp)
    d = pad_data(data, Lp)
    args = shard((*st, d.X, d.Y, d.W), mesh)
    hyp = tuple(jnp.float32(v) for v in settings)
    if leaf_loop is None:
        cpu = all(d.platform == "cpu" for d in mesh.devices.flat)
        leaf_loop = "map" if cpu and mesh.size > 1 else "vmap"
    if leaf_loop not in ("vmap", "map"):
        raise ValueError(f"leaf_loop must be vmap or map, got {leaf_loop!r}")
    fn = _lm_fn(mesh, int(chunk), int(iterations) if return_history else 1, leaf_loop)
    p, lam, act, loss, it, hist = unpad(fn(*args, hyp, jnp.int32(iterations)), L)
    out = train.LMState(p, lam, act, loss, it)
    return (out, hist) if return_history else out


def train_leaves(state, data: train.LeafData, *, n: int, keys=None, devices=None, **hyper):
    """``rrf.model.train.train_leaves`` sharded: AdamState -> n Adam steps, LMState -> up to n LM iterations."""
    if isinstance(state, train.AdamState):
        if keys is None:
            raise ValueError("Adam training needs per-leaf keys")
        return adam_train(state, data, keys, steps=n, devices=devices, **hyper)
    if isinstance(state, train.LMState):
        return lm_train(state, data, iterations=n, devices=devices, **hyper)
    raise TypeError(f"unsupported train state {type(state).__name__}")
