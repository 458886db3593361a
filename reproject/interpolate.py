"""Top-level API: B-frames between two I-frames by bidirectional scene reprojection.

``interpolate(prev, next, n)`` returns the n - 1 B-frames at alpha = k / n, k = 1..n-1, between
I-frame ``prev`` at t (needs rgb, depth, fwd) and ``next`` at t + 1 (needs rgb, depth, bwd).
Per frame: linear rgb (H, W, 3), the fail mask (no search converged; the fallback was used), the
fail fraction, and the time in ms (wall clock of the compiled frame function up to
block_until_ready, after a warm-up call that compiles it; plus the host callback, if any).

Fallbacks for failed pixels: "residual" (the lower-residual direction's own colour, in the
compiled function) or a callable ``fallback(mask, alpha) -> (H, W, 3)`` that re-renders; it is
called on the host with the boolean mask (only when some pixel failed) and its image replaces
exactly the masked pixels.
"""
from __future__ import annotations

import math
import time
from typing import Callable, NamedTuple, Sequence, Union

import jax
import jax.numpy as jnp
import numpy as np

from frames.exr import FrameBuffers

from .blend import shade
from .init import build_seeds
from .params import SearchParams
from .sample import pixel_centers
from .search import search

Fallback = Union[str, Callable[[np.ndarray, float], np.ndarray]]


class BFrame(NamedTuple):
    k: int | None  # index in 1..n-1 (None for a single reproject_alpha call)
    alpha: float
    rgb: np.ndarray  # (H, W, 3) float32 linear radiance
    fail: np.ndarray  # (H, W) bool
    fail_fraction: float
    ms: float  # reproject_ms + fallback_ms
    reproject_ms: float
    fallback_ms: float
    source: np.ndarray  # (H, W) int32, blend.BLEND_FORWARD ... blend.FAILED


class _FrameOut(NamedTuple):
    rgb: jnp.ndarray
    fail: jnp.ndarray
    fail_fraction: jnp.ndarray
    source: jnp.ndarray
    disp_f: jnp.ndarray  # p - q^f, (H, W, 2): the latest-frame seed of the next B-frame
    disp_b: jnp.ndarray  # p - q^b
    res_f: jnp.ndarray
    res_b: jnp.ndarray
    z_f: jnp.ndarray
    z_b: jnp.ndarray


def _frame(rgb0, z0, vf, rgb1, z1, vb, alpha, disp_f, disp_b, scale_f, scale_b, params: SearchParams) -> _FrameOut:
    """One B-frame; arrays and scalars only (``params`` is a pytree: eps traced, the rest static)."""
    h, w = z0.shape
    p = pixel_centers(h, w, rgb0.dtype)
    a = jnp.asarray(alpha, rgb0.dtype)
    flags = (params.plain, params.dual, params.latest)
    seeds_f = build_seeds(p, vb, a, disp_f, scale_f, *flags)
    seeds_b = build_seeds(p, vf, 1.0 - a, disp_b, scale_b, *flags)
    fwd = search(vf, z0, a, seeds_f, params.iterations, params.eps1, params.eps2)
    bwd = search(vb, z1, 1.0 - a, seeds_b, params.iterations, params.eps1, params.eps2)
    sh = shade(rgb0, rgb1, vf, vb, fwd, bwd, a, params.eps1, params.eps2, params.color_filter, params.fill)
    return _FrameOut(
        rgb=sh.rgb, fail=sh.fail, fail_fraction=jnp.mean(sh.fail.astype(jnp.float32)), source=sh.source,
        disp_f=p - fwd.pos, disp_b=p - bwd.pos, res_f=fwd.residual, res_b=bwd.residual, z_f=fwd.depth, z_b=bwd.depth,
    )


frame_fn = jax.jit(_frame)


def _frames_batched(rgb0, z0, vf, rgb1, z1, vb, alphas, params: SearchParams) -> _FrameOut:
    zeros = jnp.zeros(z0.shape + (2,), rgb0.dtype)
    one = lambda a: _frame(rgb0, z0, vf, rgb1, z1, vb, a, zeros, zeros, 0.0, 0.0, params)
    return jax.vmap(one)(alphas)


#: All B-frames of a list of alphas in one vmapped call (no latest-frame chaining).
frames_batched_fn = jax.jit(_frames_batched)


def check_n(n) -> int:
    """n as an int >= 1, else ValueError."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be an integer >= 1 (number of frame intervals), got {n!r}")
    return int(n)


def check_pair(prev: FrameBuffers, next: FrameBuffers) -> tuple[np.ndarray, ...]:
    """Validate the two I-frames; return float32 (rgb0, z0, vf, rgb1, z1, vb). ValueError with one line."""
    if prev.fwd is None:
        raise ValueError("prev frame has no forward flow (channels fwd.X, fwd.Y, fwd.Z)")
    if next.bwd is None:
        raise ValueError("next frame has no backward flow (channels bwd.X, bwd.Y, bwd.Z)")
    out = []
    for frame_name, fr, flow_name in (("prev", prev, "fwd"), ("next", next, "bwd")):
        rgb = np.asarray(fr.rgb, np.float32)
        z = np.asarray(fr.depth, np.float32)
        v = np.asarray(getattr(fr, flow_name), np.float32)
        if z.ndim != 2 or z.shape[0] < 1 or z.shape[1] < 1:
            raise ValueError(f"{frame_name} frame: depth must be (H, W) with H, W >= 1, got shape {z.shape}")
        for nm, arr in (("rgb", rgb), (flow_name, v)):
            if arr.shape != z.shape + (3,):
                raise ValueError(f"{frame_name} frame: {nm} has shape {arr.shape}, expected {z.shape + (3,)}")
            if not np.isfinite(arr).all():
                raise ValueError(f"{frame_name} frame: {nm} contains NaN or infinite values")
        if np.isnan(z).any():
            raise ValueError(f"{frame_name} frame: depth contains NaN")
        if (z < 0).any():
            raise ValueError(f"{frame_name} frame: depth has negative values")
        out += [rgb, z, v]
    if out[1].shape != out[4].shape:
        raise ValueError(f"frame sizes differ: prev is {out[1].shape[1]}x{out[1].shape[0]}, next is {out[4].shape[1]}x{out[4].shape[0]} (WxH)")
    return tuple(out)


def _apply_fallback(fallback: Fallback, rgb: np.ndarray, fail: np.ndarray, alpha: float) -> tuple[np.ndarray, float]:
    if isinstance(fallback, str):
        if fallback != "residual":
            raise ValueError(f"fallback must be 'residual' or a callable, got {fallback!r}")
        return rgb, 0.0
    if not callable(fallback):
        raise ValueError(f"fallback must be 'residual' or a callable, got {fallback!r}")
    if not fail.any():
        return rgb, 0.0
    t0 = time.perf_counter()
    img = np.asarray(fallback(fail.copy(), float(alpha)), np.float32)
    if img.shape != rgb.shape:
        raise ValueError(f"fallback callback returned shape {img.shape}, expected {rgb.shape}")
    if not np.isfinite(img[fail]).all():
        raise ValueError("fallback callback returned NaN or infinite values on failed pixels")
    out = np.where(fail[..., None], img, rgb)
    return out, (time.perf_counter() - t0) * 1e3


def _to_bframe(k, alpha, out: _FrameOut, ms: float, fallback: Fallback) -> BFrame:
    rgb = np.asarray(out.rgb, np.float32)
    fail = np.asarray(out.fail, bool)
    rgb, fb_ms = _apply_fallback(fallback, rgb, fail, alpha)
    return BFrame(k=k, alpha=float(alpha), rgb=rgb, fail=fail, fail_fraction=float(fail.mean()), ms=ms + fb_ms,
                  reproject_ms=ms, fallback_ms=fb_ms, source=np.asarray(out.source))


def _timed(fn, *args):
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    return out, (time.perf_counter() - t0) * 1e3


def reproject_alpha(prev: FrameBuffers, next: FrameBuffers, alpha: float, params: SearchParams = SearchParams(),
                    fallback: Fallback = "residual") -> BFrame:
    """One B-frame at any alpha in [0, 1] (no latest-frame seed: it duplicates plain). ms includes compilation on a first call."""
    a = float(alpha)
    if not (0.0 <= a <= 1.0):
        raise ValueError(f"alpha must lie in [0, 1], got {alpha!r}")
    arrs = check_pair(prev, next)
    zeros = np.zeros(arrs[1].shape + (2,), np.float32)
    out, ms = _timed(frame_fn, *arrs, np.float32(a), zeros, zeros, np.float32(0), np.float32(0), params)
    return _to_bframe(None, a, out, ms, fallback)


def interpolate(prev: FrameBuffers, next: FrameBuffers, n: int, params: SearchParams = SearchParams(),
                fallback: Fallback = "residual", batch: bool = False, warmup: bool = True) -> list[BFrame]:
    """The n - 1 B-frames at alpha = k / n between ``prev`` (t) and ``next`` (t + 1).

    Latest-frame seeds chain through k = 1, 2, ...: frame k reuses frame k - 1's displacement.
    ``batch=True`` computes all frames in one vmapped call (needs params.latest = False; each
    frame's ms is then the call's time / (n - 1)). ``warmup`` runs the compiled function once
    before timing, so ms excludes compilation. Raises ValueError on bad input (one line).
    """
    n = check_n(n)
    arrs = check_pair(prev, next)
    if not isinstance(fallback, str) and not callable(fallback):
        raise ValueError(f"fallback must be 'residual' or a callable, got {fallback!r}")
    if isinstance(fallback, str) and fallback != "residual":
        raise ValueError(f"fallback must be 'residual' or a callable, got {fallback!r}")
    if n == 1:
        return []
    alphas = [k / n for k in range(1, n)]
    if batch:
        if params.latest:
            raise ValueError("batch=True cannot chain latest-frame seeds; use SearchParams(latest=False)")
        a = np.asarray(alphas, np.float32)
        if warmup:
            _timed(frames_batched_fn, *arrs, a, params)
        out, ms = _timed(frames_batched_fn, *arrs, a, params)
        per = ms / len(alphas)
        return [_to_bframe(k, alphas[k - 1], jax.tree_util.tree_map(lambda x: x[k - 1], out), per, fallback)
                for k in range(1, n)]

    zeros = jnp.zeros(arrs[1].shape + (2,), jnp.float32)
    dev = [jnp.asarray(x) for x in arrs]
    if warmup:
        _timed(frame_fn, *dev, np.float32(alphas[0]), zeros, zeros, np.float32(0), np.float32(0), params)
    frames: list[BFrame] = []
    disp_f, disp_b, prev_alpha = zeros, zeros, None
    for k, a in enumerate(alphas, start=1):
        if prev_alpha is None:
            sf = sb = 0.0  # no previous B-frame: the latest seed degenerates to plain
        else:
            sf, sb = a / prev_alpha, (1.0 - a) / (1.0 - prev_alpha)
        out, ms = _timed(frame_fn, *dev, np.float32(a), disp_f, disp_b, np.float32(sf), np.float32(sb), params)
        disp_f, disp_b, prev_alpha = out.disp_f, out.disp_b, a
        frames.append(_to_bframe(k, a, out, ms, fallback))
    return frames
