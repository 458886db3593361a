"""The B-frame kernel: all n - 1 B-frames of one I-frame interval in one compiled call.

Computes what ``reproject.dense`` computes (the rules of search.py, init.py and blend.py) with
fewer texel fetches per pixel:
- packed buffers: each I-frame is one (H*W, 8) buffer (flow x, y, r, g, b, depth, flow z, 0), so the
  final lookup of a search reads the interpolated channels (flow xy for the residual, colour) in one
  bilinear fetch of the first five and depth and flow z in one fetch of the nearest texel, which is
  one of the four corners (sample.corners); both fetches are materialised once (``materialize``).
- the first plain iteration reads the flow at the pixel centre itself (bilinear there is that texel).
- one cross-colour lookup per pixel (the better pair's other frame, both frames' colour stacked in
  one buffer) instead of one per direction.
- extra seeds (``extra_seeds="where_needed"``): the first enabled seed runs everywhere; the others
  only where its two searches did not both converge on the same surface, on a compacted set of at
  most the smallest of a few fixed bucket sizes that holds them (``jnp.nonzero`` with a static
  size, ``lax.switch`` over the buckets, the last one the whole frame). Static shapes throughout: nothing recompiles because the content or the fail count of a frame changed.
- optional nearest flow lookups for the first ``nearest_iterations`` iterations (the last one
  stays bilinear).
- ``lax.scan`` over the alphas of the interval carries the latest-frame displacement on the device.

Every traced compile of ``interval_fn`` increments ``TRACES["interval"]`` (tests count them).
"""
from __future__ import annotations

import collections
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from frames.fusion import materialize

from .blend import Shading, classify, compose, depth_agree, pair_forward, silhouette_mask
from .params import SearchParams
from .sample import bilinear_flat, corners, lerp2, nearest_flat, pixel_centers
from .search import seed_choice

TRACES: collections.Counter = collections.Counter()

SEED_KINDS = ("plain", "dual", "latest")


class Hit(NamedTuple):
    """A search's outcome at its final position q, flat (..., N) leading shape."""

    pos: jnp.ndarray  # (..., 2) q (x, y) px
    residual: jnp.ndarray  # e px, +inf off screen
    depth: jnp.ndarray  # Z[q] + s V[q].z (nearest)
    inside: jnp.ndarray  # q on the screen
    color: jnp.ndarray  # (..., 3) I[q] (colour filter)
    vq: jnp.ndarray  # (..., 2) V[q].xy (bilinear)


class FrameOut(NamedTuple):
    rgb: jnp.ndarray  # (H, W, 3)
    fail: jnp.ndarray  # (H, W) bool
    source: jnp.ndarray  # (H, W) int32
    fail_fraction: jnp.ndarray
    extra_count: jnp.ndarray  # pixels that ran the extra seeds (int32; 0 without extra seeds)
    disp_f: jnp.ndarray  # (N, 2) p - q^f: the next frame's latest seed
    disp_b: jnp.ndarray


class Buffers(NamedTuple):
    """One interval's packed inputs (built once per interval)."""

    pf: jnp.ndarray  # (N, 8) frame t with its forward flow
    pb: jnp.ndarray  # (N, 8) frame t + 1 with its backward flow
    colors: jnp.ndarray  # (2N, 3): frame t's colour, then frame t + 1's
    p: jnp.ndarray  # (N, 2) pixel centres


def pack(rgb, z, v) -> jnp.ndarray:
    """(N, 8) buffer: flow x, flow y, r, g, b (interpolated), depth, flow z (nearest), 0."""
    h, w = z.shape
    return jnp.concatenate([v[..., :2], rgb, z[..., None], v[..., 2:3], jnp.zeros((h, w, 1), rgb.dtype)],
                           -1).reshape(h * w, 8)


#: pack()'s depth column (shade_pass's silhouette test reads it; keep it with the layout).
PACK_DEPTH = 5


def buffers(rgb0, z0, vf, rgb1, z1, vb) -> Buffers:
    h, w = z0.shape
    n = h * w
    return Buffers(pack(rgb0, z0, vf), pack(rgb1, z1, vb),
                   jnp.concatenate([rgb0.reshape(n, 3), rgb1.reshape(n, 3)], 0),
                   pixel_centers(h, w, rgb0.dtype).reshape(n, 2))


def final_lookup(packed, h, w, p, q, s, color_filter: str) -> Hit:
    """The four texels around q, fetched once: residual, extrapolated depth, colour, flow at q.

    The interpolated channels (flow xy, colour) come from one bilinear lookup of the packed rows'
    first five channels, depth and flow z from one gather at the nearest corner's index (the same
    texel as ``nearest``: the corner right where fu >= 0.5, down where fv >= 0.5), both materialised
    once (``materialize``)."""
    c = corners(h, w, q)
    right, down = c.fu >= 0.5, c.fv >= 0.5
    k_near = jnp.where(down, jnp.where(right, c.k11, c.k10), jnp.where(right, c.k01, c.k00))
    near = packed[k_near][..., 2:7]  # r, g, b, depth, flow z of the nearest texel
    li = slice(0, 5) if color_filter == "bilinear" else slice(0, 2)  # the interpolated channels
    interp = lerp2(packed[c.k00, li], packed[c.k01, li], packed[c.k10, li], packed[c.k11, li], c.fu, c.fv)
    near, interp = materialize((near, interp), s)
    vq = interp[..., 0:2]
    color = interp[..., 2:5] if color_filter == "bilinear" else near[..., 0:3]
    d = q + s * vq - p
    inside = (q[..., 0] >= 0) & (q[..., 0] < w) & (q[..., 1] >= 0) & (q[..., 1] < h)
    e = jnp.where(inside, jnp.hypot(d[..., 0], d[..., 1]), jnp.inf)
    return Hit(q, e, near[..., 3] + s * near[..., 4], inside, color, vq)


def iterate(vflat, h, w, p, s, q, n_nearest: int, n_bilinear: int):
    """The fixed-point iteration q <- p - s V[q].xy: ``n_nearest`` nearest steps, then ``n_bilinear`` bilinear."""
    q = jax.lax.fori_loop(0, n_nearest, lambda _, q: p - s * nearest_flat(vflat, h, w, q), q)
    return jax.lax.fori_loop(0, n_bilinear, lambda _, q: p - s * bilinear_flat(vflat, h, w, q), q)


def _search(kind, own, other, h, w, p, idx, s, disp, scale, params: SearchParams) -> Hit:
    """Search of seed ``kind`` in the I-frame ``own`` (packed) at pixels ``idx`` (None: all)."""
    pp = p if idx is None else p[idx]
    vflat = own[:, 0:2]
    m = params.iterations
    n_near = min(params.nearest_iterations, max(m - 1, 0))
    at = (lambda a: a) if idx is None else (lambda a: a[idx])
    if kind == "plain" and m >= 1:  # q_1 = p - s V[p]: the texel at the pixel centre, no interpolation
        q = iterate(vflat, h, w, pp, s, pp - s * at(vflat), max(n_near - 1, 0), m - max(n_near, 1))
    else:
        if kind == "plain":
            q0 = pp
        elif kind == "dual":  # p + s * V_other[p].xy (other direction's flow at the pixel centre)
            q0 = pp + s * at(other[:, 0:2])
        else:  # latest: p - scale * d'
            q0 = pp - scale * at(disp)
        q = iterate(vflat, h, w, pp, s, q0, n_near, m - n_near)
    return final_lookup(own, h, w, pp, q, s, params.color_filter)


def _best(hits: list[Hit], params: SearchParams) -> Hit:
    """search.best_of_seeds over a list of hits; the pick as a chain of selects (XLA's CPU gather of
    ``take_along_axis`` over the seed axis costs several times the search itself)."""
    if len(hits) == 1:
        return hits[0]
    k = seed_choice(jnp.stack([x.residual for x in hits]), jnp.stack([x.depth for x in hits]),
                    jnp.stack([x.inside for x in hits]), params.eps1, params.eps2)
    out = hits[-1]
    for i in range(len(hits) - 2, -1, -1):
        m = k == i
        out = Hit(*(jnp.where(m.reshape(m.shape + (1,) * (a.ndim - m.ndim)), a, b) for a, b in zip(hits[i], out)))
    return out


def first_pass(buf: Buffers, h, w, a, disp_f, disp_b, sf, sb, params: SearchParams) -> tuple[Hit, Hit]:
    """Forward and backward hits of the first enabled seed (or of every seed with extra_seeds="everywhere")."""
    kinds = [k for k in SEED_KINDS if getattr(params, k)]
    if params.extra_seeds != "where_needed":
        run = kinds
    else:
        run = kinds[:1]
    fwd = _best([_search(k, buf.pf, buf.pb, h, w, buf.p, None, a, disp_f, sf, params) for k in run], params)
    bwd = _best([_search(k, buf.pb, buf.pf, h, w, buf.p, None, 1.0 - a, disp_b, sb, params) for k in run], params)
    return fwd, bwd


def needs_extra(fwd: Hit, bwd: Hit, params: SearchParams) -> jnp.ndarray:
    """(N,) pixels whose first-seed searches did not both converge on the same surface."""
    cf = fwd.inside & (fwd.residual < params.eps1)
    cb = bwd.inside & (bwd.residual < params.eps1)
    return ~(cf & cb & depth_agree(fwd.depth, bwd.depth, params.eps2))


#: Capacities of the compacted extra-seed set, as fractions of the frame's pixels: a frame runs the
#: extra seeds on the smallest bucket that holds its pixels (``lax.switch``; every bucket is compiled
#: once, so a changing count never recompiles), at most 4x the work of an exact fit.
BUCKETS = (1 / 64, 1 / 16, 1 / 8, 1 / 4, 1.0)


def bucket_sizes(n_pixels: int) -> tuple[int, ...]:
    """Static bucket sizes for an N-pixel frame: ceil(f * N) rounded up to 64, at most N, distinct."""
    sizes = sorted({int(min(n_pixels, 64 * int(np.ceil(np.ceil(f * n_pixels) / 64)))) for f in BUCKETS})
    return tuple(sizes)


def extra_pass(buf: Buffers, h, w, a, disp_f, disp_b, sf, sb, fwd: Hit, bwd: Hit, params: SearchParams):
    """(fwd, bwd, count): the other enabled seeds at the pixels ``needs_extra`` selects, merged in."""
    kinds = [k for k in SEED_KINDS if getattr(params, k)]
    if params.extra_seeds != "where_needed" or len(kinds) == 1:
        return fwd, bwd, jnp.zeros((), jnp.int32)
    rest = kinds[1:]
    n = h * w
    need = needs_extra(fwd, bwd, params)
    count = jnp.sum(need, dtype=jnp.int32)
    slot = jnp.cumsum(need, dtype=jnp.int32) - 1  # each needed pixel's place in the compacted list

    def run(size):
        def go():
            # the needed pixels in pixel order, then n (unused): a scan and a scatter (cheaper than
            # jnp.nonzero on XLA's CPU backend)
            idx = jnp.full(size, n, jnp.int32).at[jnp.where(need, slot, size)].set(jnp.arange(n, dtype=jnp.int32),
                                                                                  mode="drop")
            ti = jnp.minimum(idx, n - 1)
            out = []
            for h0, own, other, s, disp, scale in ((fwd, buf.pf, buf.pb, a, disp_f, sf), (bwd, buf.pb, buf.pf, 1.0 - a, disp_b, sb)):
                cands = [Hit(*(x[ti] for x in h0))] + [_search(k, own, other, h, w, buf.p, ti, s, disp, scale, params) for k in rest]
                best = materialize(_best(cands, params), s)  # else XLA fuses the seed choice into the merge
                # merged back by a scatter of the compacted rows (the unused slots' index n is dropped):
                # a gather of every pixel's slot with a select costs twice as much at a few % needed
                out.append(Hit(*(full.at[idx].set(b, mode="drop") for full, b in zip(h0, best))))
            return tuple(out)
        return go

    sizes = bucket_sizes(n)
    if len(sizes) == 1:
        f, b = run(sizes[0])()
    else:
        branch = jnp.searchsorted(jnp.asarray(sizes, jnp.int32), count, side="left")
        f, b = jax.lax.switch(branch, [run(k) for k in sizes])
    return f, b, count


def shade_pass(buf: Buffers, h, w, a, fwd: Hit, bwd: Hit, params: SearchParams) -> Shading:
    """Visibility rules and colour: the hits' own colours and one cross-colour lookup per pixel."""
    n = h * w
    vis = classify(fwd, bwd, a, params.eps1, params.eps2, params.fill)
    sel = pair_forward(vis)
    pos = jnp.where(sel[:, None], fwd.pos + fwd.vq, bwd.pos + bwd.vq)
    offset = jnp.where(sel, n, 0)  # forward pair: frame t + 1's colour; backward pair: frame t's
    look = bilinear_flat if params.color_filter == "bilinear" else nearest_flat
    cross = materialize(look(buf.colors, h, w, pos, offset), a)  # one fused fetch, however many consumers
    sil = None
    if params.silhouettes != "nearer":  # blend.silhouette_mask: one nearest depth fetch per pixel in the other frame
        sil = silhouette_mask(vis, fwd.depth, bwd.depth, fwd.pos + fwd.vq, bwd.pos + bwd.vq, h, w, params.eps2,
                              lambda q: nearest_flat(buf.pb[:, PACK_DEPTH], h, w, q),
                              lambda q: nearest_flat(buf.pf[:, PACK_DEPTH], h, w, q))
    sh = compose(vis, a, fwd.color, bwd.color, cross, params.color_tol, sil, params.silhouettes == "mix")
    return Shading(sh.rgb.reshape(h, w, 3), sh.fail.reshape(h, w), sh.source.reshape(h, w))


def frame(buf: Buffers, h, w, a, disp_f, disp_b, sf, sb, params: SearchParams) -> FrameOut:
    """One B-frame at alpha ``a`` with latest-seed displacements ``disp_*`` (N, 2) scaled by sf, sb."""
    a = jnp.asarray(a, buf.p.dtype)
    fwd, bwd = first_pass(buf, h, w, a, disp_f, disp_b, sf, sb, params)
    fwd, bwd, count = extra_pass(buf, h, w, a, disp_f, disp_b, sf, sb, fwd, bwd, params)
    sh = shade_pass(buf, h, w, a, fwd, bwd, params)
    return FrameOut(sh.rgb, sh.fail, sh.source, jnp.mean(sh.fail.astype(jnp.float32)), count,
                    buf.p - fwd.pos, buf.p - bwd.pos)


class IntervalOut(NamedTuple):
    rgb: jnp.ndarray  # (K, H, W, 3)
    fail: jnp.ndarray  # (K, H, W)
    source: jnp.ndarray  # (K, H, W)
    fail_fraction: jnp.ndarray  # (K,)
    extra_count: jnp.ndarray  # (K,)


def _interval(rgb0, z0, vf, rgb1, z1, vb, alphas, scales_f, scales_b, params: SearchParams) -> IntervalOut:
    TRACES["interval"] += 1
    h, w = z0.shape
    buf = buffers(rgb0, z0, vf, rgb1, z1, vb)
    zeros = jnp.zeros((h * w, 2), rgb0.dtype)

    def body(carry, xs):
        a, sf, sb = xs
        o = frame(buf, h, w, a, carry[0], carry[1], sf, sb, params)
        return (o.disp_f, o.disp_b), IntervalOut(o.rgb, o.fail, o.source, o.fail_fraction, o.extra_count)

    return jax.lax.scan(body, (zeros, zeros), (alphas, scales_f, scales_b))[1]


#: All B-frames of an interval: (rgb0, z0, vf, rgb1, z1, vb, alphas (K,), scales_f (K,), scales_b (K,), params).
interval_fn = jax.jit(_interval)


def latest_scales(alphas) -> tuple[np.ndarray, np.ndarray]:
    """Latest-seed scales per frame (float64 ratios rounded once): alpha / alpha' forward,
    (1 - alpha) / (1 - alpha') backward; 0 for the first frame (no previous B-frame)."""
    sf = [0.0] + [a / b for a, b in zip(alphas[1:], alphas[:-1])]
    sb = [0.0] + [(1.0 - a) / (1.0 - b) for a, b in zip(alphas[1:], alphas[:-1])]
    return np.asarray(sf, np.float32), np.asarray(sb, np.float32)
