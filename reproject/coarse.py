"""Coarse-to-fine start of the fixed-point search (``reproject.kernel``, ``coarse_levels`` > 0).

The flows are smooth away from edges, so the fixed point q + s V[q].xy = p is solved first on an image
downsampled by f = 2^k, and its displacement p - q, upsampled, is where the full-resolution search starts
(a few finishing iterations there; the usual final lookup and residual test decide).

Conventions (``reproject.sample``): positions (x, y) in pixels, pixel centres at (j + 0.5, i + 0.5). Coarse
texel (ic, jc) covers the full-resolution block of rows f ic .. f ic + f - 1 and columns f jc .. f jc + f - 1,
so a full-resolution position x sits at coarse position x / f (block centres map to coarse pixel centres).
Frames whose size is not a multiple of f are padded by edge replication (clamp-to-edge).

Downsampling rule (conservative at depth edges): a coarse texel is read from the 2 x 2 full-resolution
texels around its block's centre (the whole block at k = 1; their mean is the bilinear value at the centre,
i.e. at the coarse pixel centre; edge-clamped where a block is cut off by the frame's border). Its depth
is the nearest of the four (the minimum; +inf only where all four are background), its flow xy the mean
of those on that nearest surface (depth within eps2 * |z_min|; all four where z_min = +inf), divided by
f (pixels shrink by f). A block straddling an edge thus moves with its foreground, the surface a
B-frame shows there; averaging two surfaces' flows would invent a motion neither has. Four texels per
block and not the whole block: on XLA's CPU backend a full block reduction costs about a full-resolution
bilinear iteration, which is what the coarse start is meant to save; the flows are smooth, the residual
test at full resolution decides, and pixels that fail it run the other seeds.
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jax import lax

from .sample import pixel_centers, window, window_image, window_lerp


def coarse_shape(height: int, width: int, levels: int) -> tuple[int, int]:
    """(Hc, Wc) = ceil(H / 2^k), ceil(W / 2^k)."""
    f = 2 ** int(levels)
    return -(-int(height) // f), -(-int(width) // f)


def pad_edge(a: jnp.ndarray, pad) -> jnp.ndarray:
    """``jnp.pad(a, pad, mode="edge")``, and ``a`` itself where nothing is padded (no full-size copy)."""
    return a if not any(hi for _, hi in pad) else jnp.pad(a, pad, mode="edge")


def downsample(flow_xy: jnp.ndarray, depth: jnp.ndarray, levels: int, eps2) -> tuple[jnp.ndarray, jnp.ndarray]:
    """(flow (Hc, Wc, C) in coarse pixels, depth (Hc, Wc)) of flow_xy (H, W, C) and depth (H, W)
    (+inf allowed) by the module's rule, from the 2 x 2 texels around each block's centre (edge clamped);
    channels 0, 1 (xy, px) are divided by f, any further ones (flow z, world units) are not; finite flow
    for finite input."""
    f = 2 ** int(levels)
    h, w = depth.shape
    hc, wc = coarse_shape(h, w, levels)
    pad = ((0, hc * f - h), (0, wc * f - w))
    z = pad_edge(depth, pad)
    v = pad_edge(flow_xy, pad + ((0, 0),))
    taps = [(i, j) for i in (f // 2 - 1, f // 2) for j in (f // 2 - 1, f // 2)]
    zs = [z[i::f, j::f] for i, j in taps]
    zmin = functools.reduce(jnp.minimum, zs)
    finite = jnp.isfinite(zmin)
    limit = jnp.where(finite, zmin + eps2 * jnp.abs(jnp.where(finite, zmin, 0.0)), jnp.inf)
    wgt = [((zk <= limit) | ~finite).astype(flow_xy.dtype) for zk in zs]  # the nearest texel always counts
    total = sum(wk[..., None] * v[i::f, j::f] for wk, (i, j) in zip(wgt, taps))
    den = sum(wgt)[..., None]
    xy = total[..., :2] / (f * den)
    return (xy if total.shape[-1] == 2 else jnp.concatenate([xy, total[..., 2:] / den], -1)), zmin


def _shifted(d: jnp.ndarray, axis: int, step: int) -> jnp.ndarray:
    """d moved by one texel along ``axis`` (step -1: each texel sees its predecessor), edge clamped."""
    n = d.shape[axis]
    if step < 0:
        return jnp.concatenate([lax.slice_in_dim(d, 0, 1, axis=axis), lax.slice_in_dim(d, 0, n - 1, axis=axis)], axis)
    return jnp.concatenate([lax.slice_in_dim(d, 1, n, axis=axis), lax.slice_in_dim(d, n - 1, n, axis=axis)], axis)


def _upsample_axis(d: jnp.ndarray, f: int, axis: int) -> jnp.ndarray:
    """Bilinear (clamp-to-edge) upsampling by f along ``axis``: output texel f i + r sits at coarse texel
    coordinate i + t_r, t_r = (r + 0.5) / f - 0.5, between texel i and its neighbour (static weights,
    no gather)."""
    prev, nxt = _shifted(d, axis, -1), _shifted(d, axis, 1)
    parts = []
    for r in range(f):
        t = (r + 0.5) / f - 0.5
        parts.append((1.0 - abs(t)) * d + abs(t) * (prev if t < 0 else nxt))
    out = jnp.stack(parts, axis=axis + 1)
    shape = d.shape[:axis] + (d.shape[axis] * f,) + d.shape[axis + 1:]
    return out.reshape(shape)


def upsample(d: jnp.ndarray, levels: int, height: int, width: int) -> jnp.ndarray:
    """(H, W, C) bilinear lookups of the coarse image d (Hc, Wc, C) at the full-resolution pixel centres
    mapped to coarse positions (x / f, y / f), clamp-to-edge (``sample.bilinear`` exactly, up to rounding)."""
    f = 2 ** int(levels)
    return _upsample_axis(_upsample_axis(d, f, 0), f, 1)[:height, :width]


def coarse_fixed_point(flow_c: jnp.ndarray, s, iterations: int) -> jnp.ndarray:
    """(Hc, Wc, 2) displacement p - q_m of the plain-seeded fixed point q <- p - s V[q] on the coarse flow
    (Hc, Wc, 2), in coarse pixels: q_1 = p - s V[p] (the texel itself), then m - 1 bilinear steps."""
    hc, wc = flow_c.shape[:2]
    p = pixel_centers(hc, wc, flow_c.dtype)
    if iterations < 1:
        return jnp.zeros_like(p)
    img = window_image(flow_c)
    q = jax.lax.fori_loop(0, iterations - 1, lambda _, q: p - s * window_lerp(img, window(hc, wc, q)), p - s * flow_c)
    return p - q


def start_displacement(flow_xy: jnp.ndarray, depth: jnp.ndarray, s, levels: int, iterations: int, eps2) -> jnp.ndarray:
    """(H * W, 2) full-resolution displacement p - q_0 of the coarse solution: the search starts at
    q_0 = p - this. flow_xy (H, W, 2) px, depth (H, W), s the flow fraction (alpha or 1 - alpha), k = levels
    >= 1, m = iterations at the coarse level. Finite for finite flow and any depth (+inf included)."""
    h, w = depth.shape
    flow_c, _ = downsample(flow_xy, depth, levels, eps2)
    d = coarse_fixed_point(flow_c, jnp.asarray(s, flow_xy.dtype), iterations)
    return (float(2 ** int(levels)) * upsample(d, levels, h, w)).reshape(h * w, 2)
