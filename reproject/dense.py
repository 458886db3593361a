"""The plain dense B-frame kernel: every enabled seed searched at every pixel, one frame per call.

The readable reference of the rules (search.py, init.py, blend.py composed directly) and the
benchmark's one-frame baseline; ``reproject.kernel`` computes the same B-frames with fewer lookups,
all frames of an interval in one call (tests/reproject/test_interval_kernel.py compares the two).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .blend import IFrameSide, shade
from .init import build_seeds
from .params import SearchParams
from .sample import pixel_centers
from .search import search


class FrameOut(NamedTuple):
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


def _frame(rgb0, z0, vf, rgb1, z1, vb, alpha, disp_f, disp_b, scale_f, scale_b, params: SearchParams) -> FrameOut:
    """One B-frame; arrays and scalars only (``params`` is a pytree: eps traced, the rest static)."""
    h, w = z0.shape
    p = pixel_centers(h, w, rgb0.dtype)
    a = jnp.asarray(alpha, rgb0.dtype)
    flags = (params.plain, params.dual, params.latest)
    seeds_f = build_seeds(p, vb, a, disp_f, scale_f, *flags)
    seeds_b = build_seeds(p, vf, 1.0 - a, disp_b, scale_b, *flags)
    fwd = search(vf, z0, a, seeds_f, params.iterations, params.eps1, params.eps2)
    bwd = search(vb, z1, 1.0 - a, seeds_b, params.iterations, params.eps1, params.eps2)
    sh = shade(IFrameSide(rgb0, z0, vf, fwd), IFrameSide(rgb1, z1, vb, bwd), a, params)
    return FrameOut(
        rgb=sh.rgb, fail=sh.fail, fail_fraction=jnp.mean(sh.fail.astype(jnp.float32)), source=sh.source,
        disp_f=p - fwd.pos, disp_b=p - bwd.pos, res_f=fwd.residual, res_b=bwd.residual, z_f=fwd.depth, z_b=bwd.depth,
    )


#: One B-frame: (rgb0, z0, vf, rgb1, z1, vb, alpha, disp_f, disp_b, scale_f, scale_b, params) -> FrameOut.
frame_fn = jax.jit(_frame)


def frames(rgb0, z0, vf, rgb1, z1, vb, alphas, params: SearchParams) -> list[FrameOut]:
    """The B-frames at ``alphas`` one call each, latest-frame seeds chained as in ``interpolate``."""
    zeros = jnp.zeros(z0.shape + (2,), jnp.float32)
    out, disp_f, disp_b, prev = [], zeros, zeros, None
    for a in alphas:
        sf, sb = (0.0, 0.0) if prev is None else (a / prev, (1.0 - a) / (1.0 - prev))
        o = frame_fn(rgb0, z0, vf, rgb1, z1, vb, jnp.float32(a), disp_f, disp_b, jnp.float32(sf), jnp.float32(sb), params)
        disp_f, disp_b, prev = o.disp_f, o.disp_b, a
        out.append(o)
    return out
