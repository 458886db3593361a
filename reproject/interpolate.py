"""Top-level API: B-frames between two I-frames by bidirectional scene reprojection.

``interpolate(prev, next, n)`` returns the n - 1 B-frames at alpha = k / n, k = 1..n-1, between
I-frame ``prev`` at t (needs rgb, depth, fwd) and ``next`` at t + 1 (needs rgb, depth, bwd).
Per frame: linear rgb (H, W, 3), the fail mask (no search converged; the fallback was used), the
fail fraction, and the time in ms (wall clock of reproject.kernel.interval_fn, which makes all n - 1
frames, one compiled B-frame program call each, up to its results on the host, divided by n - 1, after
a warm-up call that compiles it; plus the host callback of that frame, if any). The dense one-frame
kernel that it replaces stays as the reference (``reproject.dense.frame_fn``).

Fallbacks for failed pixels: "residual" (the lower-residual direction's own colour, in the
compiled function) or a callable ``fallback(mask, alpha) -> (H, W, 3)`` that re-renders; it is
called on the host with the boolean mask (only when some pixel failed) and its image replaces
exactly the masked pixels. A callable that also has ``many(masks, alphas) -> (images, costs)``
(:class:`BatchFallback`) gets all of an interval's frames with failed pixels in one call (a
renderer can shade them together); the call's wall time is split over those frames in proportion
to the ``costs`` it reports (its own per-frame work, any unit).
"""
from __future__ import annotations

import time
from typing import Callable, NamedTuple, Protocol, Union

import jax
import numpy as np

from frames.exr import FrameBuffers

from .blend import FAILED
from .flow_hints import FLOW_SOURCES
from .kernel import interval_fn, latest_scales
from .params import SearchParams

Fallback = Union[str, Callable[[np.ndarray, float], np.ndarray]]


class BatchFallback(Protocol):
    """A fallback that can re-render several frames' failed pixels in one call."""

    def __call__(self, mask: np.ndarray, alpha: float) -> np.ndarray: ...

    def many(self, masks: list, alphas: list) -> tuple[list, list]:
        """(images (H, W, 3) per frame, costs >= 0 per frame: how the call's time splits over them)."""


class BFrame(NamedTuple):
    k: int | None  # index in 1..n-1 (None for a single reproject_alpha call)
    alpha: float
    rgb: np.ndarray  # (H, W, 3) float32 linear radiance
    fail: np.ndarray  # (H, W) bool
    fail_fraction: float
    ms: float  # reproject_ms + fallback_ms
    reproject_ms: float  # this frame's share of the interval's reprojection (checks, transfers, compiled call) / (n - 1)
    fallback_ms: float
    source: np.ndarray  # (H, W) int32, blend.BLEND_FORWARD ... blend.FAILED
    extra_fraction: float = 0.0  # pixels that ran the extra seeds (reproject.kernel.extra_pass)

    @property
    def unconverged(self) -> np.ndarray:
        """(H, W) bool: no search converged (the frame file's ``fail`` channel, docs/design.md)."""
        return self.source == FAILED

    @property
    def rejected(self) -> np.ndarray:
        """(H, W) bool: a search converged but a rule (``color_tol``, ``silhouettes="reject"``) marked the
        pixel failed, so the fallback shaded it (the frame file's ``rejected`` channel)."""
        return self.fail & (self.source != FAILED)

    def frame_channels(self) -> dict:
        """The frame file's channels: R, G, B, ``fail`` (no search converged) and ``rejected``."""
        return {"R": self.rgb[..., 0], "G": self.rgb[..., 1], "B": self.rgb[..., 2],
                "fail": self.unconverged.astype(np.float32), "rejected": self.rejected.astype(np.float32)}


def check_n(n) -> int:
    """n as an int >= 1, else ValueError."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be an integer >= 1 (number of frame intervals), got {n!r}")
    return int(n)


def check_pair(prev: FrameBuffers, next: FrameBuffers) -> tuple[np.ndarray, ...]:
    """Validate the two I-frames; return float32 (rgb0, z0, vf, rgb1, z1, vb). ValueError with one line."""
    if prev.fwd is None:
        raise ValueError(f"prev frame has no forward flow (channels fwd.X, fwd.Y, fwd.Z): {FLOW_SOURCES['fwd']}")
    if next.bwd is None:
        raise ValueError(f"next frame has no backward flow (channels bwd.X, bwd.Y, bwd.Z): {FLOW_SOURCES['bwd']}")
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
    out = _check_image(fallback(fail.copy(), float(alpha)), rgb, fail)
    return out, (time.perf_counter() - t0) * 1e3


def _run(arrs, alphas: list[float], params: SearchParams, warmup: bool, host_ms: float = 0.0):
    """All frames at ``alphas`` (reproject.kernel.interval_fn), moved to the host; (host arrays, ms):
    the buffers' transfer to the device, the call and the results' transfer, plus ``host_ms`` (the
    caller's checks of its inputs), so the B-frames' reported time is all of their reprojection's host
    and device work (``warmup``: one untimed call first, so compilation is excluded)."""
    sf, sb = latest_scales(alphas)

    def call():
        dev = jax.device_put(list(arrs), may_alias=False)  # one transfer call for all six, copied
        return interval_fn(*dev, np.asarray(alphas, np.float32), sf, sb, params)

    if warmup:
        jax.block_until_ready(call())
    t0 = time.perf_counter()
    out = jax.device_get(call())
    return out, (time.perf_counter() - t0) * 1e3 + host_ms


def _check_image(img, rgb: np.ndarray, fail: np.ndarray) -> np.ndarray:
    img = np.asarray(img, np.float32)
    if img.shape != rgb.shape:
        raise ValueError(f"fallback callback returned shape {img.shape}, expected {rgb.shape}")
    shaded = img[fail]
    if not np.isfinite(shaded).all():
        raise ValueError("fallback callback returned NaN or infinite values on failed pixels")
    out = rgb.copy()  # the failed pixels' colours over the reprojected frame (half the time of np.where)
    out[fail] = shaded
    return out


def _apply_many(fallback, rgbs: list, fails: list, alphas) -> tuple[list, list]:
    """``fallback.many`` over the frames with failed pixels: (images, fallback ms per frame)."""
    todo = [i for i, f in enumerate(fails) if f.any()]
    ms = [0.0] * len(rgbs)
    if not todo:
        return rgbs, ms
    t0 = time.perf_counter()  # the call and the composite of its images over the B-frames (as _apply_fallback times them)
    imgs, costs = fallback.many([fails[i].copy() for i in todo], [float(alphas[i]) for i in todo])
    if len(imgs) != len(todo) or len(costs) != len(todo):
        raise ValueError(f"fallback.many returned {len(imgs)} images and {len(costs)} costs for {len(todo)} frames")
    out = list(rgbs)
    for j, i in enumerate(todo):
        out[i] = _check_image(imgs[j], rgbs[i], fails[i])
    wall = (time.perf_counter() - t0) * 1e3
    c = np.maximum(np.asarray(costs, np.float64), 0.0)
    share = c / c.sum() if c.sum() > 0 else np.full(len(todo), 1.0 / len(todo))
    for j, i in enumerate(todo):
        ms[i] = wall * float(share[j])
    return out, ms


def _frames(out, alphas, ms_each: float, fallback: Fallback, n_pixels: int) -> list[BFrame]:
    rgbs = [np.asarray(out.rgb[i], np.float32) for i in range(len(alphas))]
    fails = [np.asarray(out.fail[i], bool) for i in range(len(alphas))]
    if callable(getattr(fallback, "many", None)):
        rgbs, fb_ms_all = _apply_many(fallback, rgbs, fails, alphas)
    else:
        done = [_apply_fallback(fallback, r, f, a) for r, f, a in zip(rgbs, fails, alphas)]
        rgbs, fb_ms_all = [d[0] for d in done], [d[1] for d in done]
    frames = []
    for i, a in enumerate(alphas):
        rgb, fail, fb_ms = rgbs[i], fails[i], fb_ms_all[i]
        frames.append(BFrame(k=i + 1, alpha=float(a), rgb=rgb, fail=fail, fail_fraction=float(out.fail_fraction[i]),
                             ms=ms_each + fb_ms, reproject_ms=ms_each, fallback_ms=fb_ms,
                             source=np.asarray(out.source[i], np.int32),
                             extra_fraction=float(out.extra_count[i]) / n_pixels))
    return frames


def reproject_alpha(prev: FrameBuffers, next: FrameBuffers, alpha: float, params: SearchParams = SearchParams(),
                    fallback: Fallback = "residual") -> BFrame:
    """One B-frame at any alpha in [0, 1] (no latest-frame seed: it duplicates plain). ms includes compilation on a first call."""
    a = float(alpha)
    if not (0.0 <= a <= 1.0):
        raise ValueError(f"alpha must lie in [0, 1], got {alpha!r}")
    t0 = time.perf_counter()
    arrs = check_pair(prev, next)
    _check_fallback(fallback)
    out, ms = _run(arrs, [a], params, warmup=False, host_ms=(time.perf_counter() - t0) * 1e3)
    return _frames(out, [a], ms, fallback, arrs[1].size)[0]._replace(k=None)


def _check_fallback(fallback) -> None:
    if isinstance(fallback, str) and fallback != "residual" or not isinstance(fallback, str) and not callable(fallback):
        raise ValueError(f"fallback must be 'residual' or a callable, got {fallback!r}")


def interpolate(prev: FrameBuffers, next: FrameBuffers, n: int, params: SearchParams = SearchParams(),
                fallback: Fallback = "residual", batch: bool = False, warmup: bool = True) -> list[BFrame]:
    """The n - 1 B-frames at alpha = k / n between ``prev`` (t) and ``next`` (t + 1).

    All frames come from reproject.kernel.interval_fn (the buffers packed once, then one call of one
    compiled B-frame program per alpha; latest-frame seeds chain through k = 1, 2, ...: frame k reuses
    frame k - 1's displacement on the device). Each frame's ``reproject_ms`` is the time of the inputs'
    checks, the buffers' transfer, the call and the results' transfer, / (n - 1); a callable ``fallback``
    is then called per frame with failed pixels and its time, the composite of its pixels included, is
    added to that frame's ``ms``. ``batch=True`` (accepted for callers of a vmapped path) needs
    params.latest = False and runs the same call. ``warmup`` runs the compiled function once before
    timing, so ms excludes compilation. Raises ValueError on bad input (one line).
    """
    t0 = time.perf_counter()
    n = check_n(n)
    arrs = check_pair(prev, next)
    _check_fallback(fallback)
    checks_ms = (time.perf_counter() - t0) * 1e3
    if n == 1:
        return []
    if batch and params.latest:
        raise ValueError("batch=True cannot chain latest-frame seeds; use SearchParams(latest=False)")
    alphas = [k / n for k in range(1, n)]
    out, ms = _run(arrs, alphas, params, warmup, host_ms=checks_ms)
    return _frames(out, alphas, ms / len(alphas), fallback, arrs[1].size)
