"""Training many small networks at once: one-network steps, jax.vmap over a leading leaf axis.

Data of L leaves is padded to a common capacity C with a per-sample weight (1 real, 0 padding;
real samples first), or a weight per sample and output channel. The loss of one network is the
weighted mean squared error over samples and the 3 output channels, in normalised output units:
``loss = sum_i w_i ||f(x_i) - y_i||^2 / (3 sum_i w_i)``, with per-channel weights
``sum_ic w_ic (f_c(x_i) - y_ic)^2 / sum_ic w_ic`` (the same when w_ic = w_i).

Optimisers (each leaf keeps its own state; no Python loop over leaves or steps in the hot path):
- Adam (optax), full batch or minibatches drawn with ``fold_in(leaf_key, step)``; many steps per
  jitted call via ``lax.fori_loop``.
- Levenberg-Marquardt, full batch: ``(J^T J + lam I) delta = J^T r`` by Cholesky, where the
  normal equations are accumulated over sample chunks from per-sample Jacobians (jacrev);
  a step is accepted if the loss decreases (then lam *= lam_dec, floored at lam_min), else rejected
  and lam *= lam_inc, retried at the same point. A leaf stops (its ``active`` flag clears) when an
  accepted step improves the loss by less than ``ftol`` (relative), the gradient max-norm is
  <= gtol, or lam exceeds lam_max.
Both are deterministic (no randomness beyond the explicit keys) and resumable: running n then m
steps from the returned state equals running n + m.

Error measures (linear radiance): ``rel_l2 = ||x - ref|| / ||ref||`` over a set of samples
(all channels) is the one the adaptive partitioning compares with its threshold (the paper's
"relative error below ~5%"); ``rel_mse = mean((x - ref)^2 / (ref^2 + 0.01))`` is docs/design.md's metric;
``per_leaf_noise_floor`` is the rel_l2 that noisy targets alone give (the noise stop rule's floor).
"""
from __future__ import annotations

from functools import partial
from typing import NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import optax

from rrf.model import mlp

_HI = jax.lax.Precision.HIGHEST


class LeafData(NamedTuple):
    """Padded per-leaf training data: X (L, C, D), Y (L, C, 3) normalised; W (L, C) per sample or
    (L, C, 3) per sample and channel; count (L,)."""

    X: np.ndarray
    Y: np.ndarray
    W: np.ndarray
    count: np.ndarray


class AdamState(NamedTuple):
    params: dict  # stacked network parameters (mlp Flax variables)
    opt_state: tuple  # stacked optax.adam state
    step: jax.Array  # (L,) int32 steps taken


class LMState(NamedTuple):
    params: dict  # stacked network parameters (mlp Flax variables)
    lam: jax.Array  # (L,) damping
    active: jax.Array  # (L,) bool, False once stopped
    loss: jax.Array  # (L,) loss at the current parameters (inf before the first iteration)
    iters: jax.Array  # (L,) int32 iterations run


def round_up(n: int, minimum: int = 8, bits: int = 3) -> int:
    """Round n up to a coarse bucket (< 2**(1 - bits) waste, 25 % for bits=3): fewer distinct
    shapes, fewer recompiles."""
    n = max(int(n), minimum)
    q = max(1 << max(n.bit_length() - bits, 0), minimum)
    return int(-(-n // q) * q)


def pad_leaves(Xs: Sequence[np.ndarray], Ys: Sequence[np.ndarray], capacity: int | None = None,
               num_leaves: int | None = None, Ws: Sequence[np.ndarray] | None = None) -> LeafData:
    """Pad per-leaf arrays (n_l, D), (n_l, 3) to (L, C, .). C defaults to round_up(max n_l);
    ``num_leaves`` > len(Xs) appends empty (all-weight-0) leaves; ``Ws`` (n_l,) sample weights
    (default 1), or (n_l, 3) weights per sample and channel (then W is (L, C, 3), the others'
    rows repeated over the channels)."""
    L = len(Xs) if num_leaves is None else int(num_leaves)
    counts = np.array([len(x) for x in Xs] + [0] * (L - len(Xs)), np.int32)
    D = Xs[0].shape[1]
    C = round_up(counts.max()) if capacity is None else int(capacity)
    if counts.max() > C:
        raise ValueError(f"capacity {C} < largest leaf {counts.max()}")
    per_channel = Ws is not None and any(np.ndim(w) == 2 for w in Ws)
    X = np.zeros((L, C, D), np.float32)
    Y = np.zeros((L, C, 3), np.float32)
    W = np.zeros((L, C, 3) if per_channel else (L, C), np.float32)
    for i, (x, y) in enumerate(zip(Xs, Ys)):
        n = len(x)
        X[i, :n], Y[i, :n] = x, y
        w = np.float32(1.0) if Ws is None else np.asarray(Ws[i], np.float32)
        W[i, :n] = w[:, None] if per_channel and np.ndim(w) == 1 else w
    return LeafData(X, Y, W, counts)


def residual_scales(W, Y):
    """Each squared residual's factor in one network's loss, (C, 1) for per-sample weights W (C,)
    (w_i / (3 sum w)) or (C, 3) for per-channel ones (w_ic / sum w)."""
    if W.ndim == Y.ndim - 1:
        return (W / (Y.shape[-1] * jnp.maximum(jnp.sum(W), 1e-30)))[:, None]
    return W / jnp.maximum(jnp.sum(W), 1e-30)


def wmse(params, X, Y, W):
    """Weighted MSE of one network over (C, D) inputs, (C, 3) targets, (C,) or (C, 3) weights."""
    r = mlp.apply(params, X) - Y
    if W.ndim == Y.ndim - 1:  # per sample (the form every fit before per-channel weights used)
        return jnp.sum(W[:, None] * r * r) / (Y.shape[-1] * jnp.maximum(jnp.sum(W), 1e-30))
    return jnp.sum(W * r * r) / jnp.maximum(jnp.sum(W), 1e-30)


@jax.jit
def leaf_losses(params, X, Y, W):
    """(L,) weighted MSE of each stacked network on its own padded data."""
    return jax.vmap(wmse)(params, X, Y, W)


# ----------------------------------------------------------------------------------------- Adam
def adam_init(params) -> AdamState:
    """Fresh Adam state for stacked parameters."""
    L = jax.tree_util.tree_leaves(params)[0].shape[0]
    opt = jax.vmap(optax.adam(1.0).init)(params)
    return AdamState(params, opt, jnp.zeros(L, jnp.int32))


def _adam_one(params, opt_state, step, X, Y, W, count, key, lr, n_steps, batch: int | None):
    tx = optax.adam(lr)

    def body(_, c):
        p, o, st = c
        if batch is None:
            xb, yb, wb = X, Y, W
        else:
            u = jax.random.uniform(jax.random.fold_in(key, st), (batch,))
            idx = jnp.minimum((u * count).astype(jnp.int32), jnp.maximum(count - 1, 0))
            xb, yb, wb = X[idx], Y[idx], W[idx]
        g = jax.grad(wmse)(p, xb, yb, wb)
        upd, o = tx.update(g, o, p)
        return optax.apply_updates(p, upd), o, st + 1

    return jax.lax.fori_loop(0, n_steps, body, (params, opt_state, step))


@partial(jax.jit, static_argnames=("batch",))
def _adam_many(params, opt_state, step, X, Y, W, count, keys, lr, n_steps, batch):
    f = partial(_adam_one, batch=batch)
    return jax.vmap(f, in_axes=(0, 0, 0, 0, 0, 0, 0, 0, None, None))(params, opt_state, step, X, Y, W, count,
                                                                     keys, lr, n_steps)


def adam_train(state: AdamState, data: LeafData, keys, *, steps: int, lr: float = 1e-2,
               batch_size: int | None = None) -> AdamState:
    """Run ``steps`` Adam steps on every leaf. keys (L, ...) are per-leaf minibatch keys."""
    if steps <= 0:
        return state
    p, o, st = _adam_many(state.params, state.opt_state, state.step, data.X, data.Y, data.W,
                          jnp.asarray(data.count, jnp.int32), keys, jnp.float32(lr),
                          jnp.int32(steps), batch=None if batch_size is None else int(batch_size))
    return AdamState(p, o, st)


# ------------------------------------------------------------------------- Levenberg-Marquardt
def lm_init(params, lam0: float = 1e-3) -> LMState:
    L = jax.tree_util.tree_leaves(params)[0].shape[0]
    return LMState(params, jnp.full(L, lam0, jnp.float32), jnp.ones(L, bool),
                   jnp.full(L, jnp.inf, jnp.float32), jnp.zeros(L, jnp.int32))


def _normal_equations(flat, unravel, X, Y, W, chunk: int):
    """(J^T J, J^T r, loss) of one network; J, r of the weighted residual, accumulated by chunks."""
    C, D = X.shape
    P = flat.shape[0]
    n = -(-C // chunk)
    pad = n * chunk - C
    s = residual_scales(W, Y)  # (C, 1) or (C, 3)
    if pad:
        X = jnp.pad(X, ((0, pad), (0, 0)))
        Y = jnp.pad(Y, ((0, pad), (0, 0)))
        s = jnp.pad(s, ((0, pad), (0, 0)))

    def f(p, x):
        out = mlp.apply(unravel(p), x)
        return out, out

    jac = jax.vmap(jax.jacrev(f, has_aux=True), in_axes=(None, 0))

    def step(carry, inp):
        JtJ, Jtr, loss = carry
        x, y, sc = inp
        J, out = jac(flat, x)  # (K, 3, P), (K, 3)
        r = out - y
        Js = J * sc[:, :, None]
        JtJ = JtJ + jnp.einsum("kop,koq->pq", Js, J, precision=_HI)
        Jtr = Jtr + jnp.einsum("kop,ko->p", Js, r, precision=_HI)
        loss = loss + jnp.sum(sc * r * r)
        return (JtJ, Jtr, loss), None

    init = (jnp.zeros((P, P), jnp.float32), jnp.zeros(P, jnp.float32), jnp.float32(0))
    xs = (X.reshape(n, chunk, D), Y.reshape(n, chunk, -1), s.reshape(n, chunk, -1))
    (JtJ, Jtr, loss), _ = jax.lax.scan(step, init, xs)
    return JtJ, Jtr, loss


def _lm_one(params, lam, active, loss, iters, X, Y, W, hyp, n_iter, chunk: int, hist_len: int):
    lam_dec, lam_inc, lam_min, lam_max, ftol, gtol = hyp
    flat, unravel = mlp.flatten(params)
    P = flat.shape[0]
    eye = jnp.eye(P, dtype=jnp.float32)
    lossf = lambda p: wmse(unravel(p), X, Y, W)  # noqa: E731
    hist = jnp.full(hist_len, jnp.nan, jnp.float32)

    def cond(c):
        return (c[0] < n_iter) & c[3]

    def body(c):
        it, flat, lam, act, loss, iters, hist = c
        JtJ, Jtr, loss0 = _normal_equations(flat, unravel, X, Y, W, chunk)
        go = jnp.max(jnp.abs(Jtr)) > gtol

        def icond(ic):
            return (~ic[1]) & (ic[0] <= lam_max) & go

        def ibody(ic):
            lm, _, cand_best, l_best = ic
            cf = jax.scipy.linalg.cho_factor(JtJ + lm * eye)
            delta = jax.scipy.linalg.cho_solve(cf, Jtr)
            cand = flat - delta
            lc = lossf(cand)
            ok = jnp.isfinite(lc) & (lc < loss0) & jnp.all(jnp.isfinite(delta))
            lm = jnp.where(ok, jnp.maximum(lm * lam_dec, lam_min), lm * lam_inc)
            return lm, ok, jnp.where(ok, cand, cand_best), jnp.where(ok, lc, l_best)

        lam, acc, new, lnew = jax.lax.while_loop(icond, ibody, (lam, jnp.bool_(False), flat, loss0))
        act = acc & (loss0 - lnew > ftol * loss0)
        return it + 1, new, lam, act, lnew, iters + 1, hist.at[it].set(lnew, mode="drop")

    c = (jnp.int32(0), flat, lam, active, loss, iters, hist)
    _, flat, lam, active, loss, iters, hist = jax.lax.while_loop(cond, body, c)
    return unravel(flat), lam, active, loss, iters, hist


@partial(jax.jit, static_argnames=("chunk", "hist_len"))
def _lm_many(params, lam, active, loss, iters, X, Y, W, hyp, n_iter, chunk: int, hist_len: int):
    f = partial(_lm_one, chunk=chunk, hist_len=hist_len)
    return jax.vmap(f, in_axes=(0, 0, 0, 0, 0, 0, 0, 0, None, None))(params, lam, active, loss, iters, X, Y, W,
                                                                     hyp, n_iter)


def lm_chunk(num_leaves: int, capacity: int, num_params: int, budget_bytes: float = 2.5e8) -> int:
    """Samples per Jacobian chunk so that L x chunk x 3 x P float32 stays within budget."""
    k = int(budget_bytes // (4 * 3 * max(num_params, 1) * max(num_leaves, 1)))
    k = max(32, min(k, capacity))
    return 1 << (k.bit_length() - 1) if k < capacity else capacity


class LMSettings(NamedTuple):
    """Levenberg-Marquardt damping and stopping (module docstring): an accepted step multiplies lam
    by ``lam_dec`` (floored at ``lam_min``), a rejected one by ``lam_inc``; a leaf stops when an
    accepted step improves its loss by less than ``ftol`` (relative), its gradient max-norm is <=
    ``gtol`` or lam exceeds ``lam_max``."""

    lam_dec: float = 0.1
    lam_inc: float = 10.0
    lam_min: float = 1e-12
    lam_max: float = 1e10
    ftol: float = 1e-6
    gtol: float = 0.0


def lm_train(state: LMState, data: LeafData, *, iterations: int, settings: LMSettings = LMSettings(),
             chunk: int | None = None, return_history: bool = False):
    """Run up to ``iterations`` LM iterations on every active leaf (vmapped, full batch).

    Returns the new LMState, or (state, history (L, iterations) loss after each iteration, NaN
    where a leaf had stopped) with return_history.
    """
    params = state.params
    L, C = data.W.shape[:2]
    if chunk is None:
        P = int(sum(np.prod(a.shape[1:]) for a in jax.tree_util.tree_leaves(params)))
        chunk = lm_chunk(L, C, P)
    hyp = tuple(jnp.float32(v) for v in settings)
    if iterations <= 0:
        out = state
        hist = jnp.full((L, 0), jnp.nan)
    else:
        p, lam, act, loss, it, hist = _lm_many(params, state.lam, state.active, state.loss, state.iters,
                                               data.X, data.Y, data.W, hyp, jnp.int32(iterations),
                                               chunk=int(chunk),
                                               hist_len=int(iterations) if return_history else 1)
        out = LMState(p, lam, act, loss, it)
    return (out, hist) if return_history else out


def train_leaves(state, data: LeafData, *, n: int, keys=None, **hyper):
    """Continue training from a state: AdamState -> n Adam steps (needs per-leaf ``keys``),
    LMState -> up to n LM iterations. ``hyper`` goes to adam_train / lm_train."""
    if isinstance(state, AdamState):
        if keys is None:
            raise ValueError("Adam training needs per-leaf keys")
        return adam_train(state, data, keys, steps=n, **hyper)
    if isinstance(state, LMState):
        return lm_train(state, data, iterations=n, **hyper)
    raise TypeError(f"unsupported train state {type(state).__name__}")


# ----------------------------------------------------------------------------------- metrics
def rel_l2(pred, ref, weight=None) -> float:
    """||pred - ref|| / ||ref|| over all samples and channels (optionally sample-weighted)."""
    p, r = np.asarray(pred, np.float64), np.asarray(ref, np.float64)
    w = np.ones(len(p)) if weight is None else np.asarray(weight, np.float64)
    num = np.sum(w[:, None] * (p - r) ** 2)
    den = np.sum(w[:, None] * r ** 2)
    return float(np.sqrt(num / max(den, 1e-30)))


def rel_mse(pred, ref) -> float:
    """docs/design.md relMSE = mean((x - ref)^2 / (ref^2 + 0.01))."""
    p, r = np.asarray(pred, np.float64), np.asarray(ref, np.float64)
    return float(np.mean((p - r) ** 2 / (r * r + 0.01)))


def per_leaf_errors(pred, ref, leaf, num_leaves: int) -> dict[str, np.ndarray]:
    """Per-leaf count, mse, rel_l2 and rel_mse (linear radiance) of samples grouped by leaf id."""
    p, r = np.asarray(pred, np.float64), np.asarray(ref, np.float64)
    leaf = np.asarray(leaf)
    cnt = np.bincount(leaf, minlength=num_leaves).astype(np.int64)
    se = np.bincount(leaf, np.sum((p - r) ** 2, 1), minlength=num_leaves)
    ss = np.bincount(leaf, np.sum(r * r, 1), minlength=num_leaves)
    rm = np.bincount(leaf, np.sum((p - r) ** 2 / (r * r + 0.01), 1), minlength=num_leaves)
    n3 = np.maximum(3 * cnt, 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        rl2 = np.where(cnt > 0, np.sqrt(se / np.maximum(ss, 1e-30)), np.nan)
    return {"count": cnt, "mse": np.where(cnt > 0, se / n3, np.nan), "rel_l2": rl2,
            "rel_mse": np.where(cnt > 0, rm / n3, np.nan)}


def per_leaf_noise_floor(var, ref, leaf, num_leaves: int) -> np.ndarray:
    """(L,) noise floor of each leaf in rel_l2 units: sqrt(sum var / sum ref^2) over its samples and
    channels, NaN for an empty leaf. ``var`` (N, 3) estimates the variance of each noisy target
    ``ref``; a prediction equal to the noise-free mean has this expected rel_l2 (squared) against ref."""
    v, r = np.asarray(var, np.float64), np.asarray(ref, np.float64)
    leaf = np.asarray(leaf)
    sv = np.bincount(leaf, np.sum(v, 1), minlength=num_leaves)
    ss = np.bincount(leaf, np.sum(r * r, 1), minlength=num_leaves)
    cnt = np.bincount(leaf, minlength=num_leaves)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(cnt > 0, np.sqrt(sv / np.maximum(ss, 1e-30)), np.nan)
