"""The B-frame kernel: all n - 1 B-frames of one I-frame interval, one compiled program per frame.

Computes what ``reproject.dense`` computes (the rules of search.py, init.py and blend.py) with
fewer and cheaper texel fetches per pixel:
- window gathers: a bilinear lookup is one gather of the 2 x 2 texels around the position
  (``sample.window_lerp``), about half the cost of four row gathers on XLA's CPU backend; the final
  lookup of a search computes its corner indices once (materialised) for the flow's and the colour's
  windows and the nearest texel's depth and flow z (one of the four corners, ``sample.window_nearest_index``).
- the first plain iteration reads the flow at the pixel centre itself (bilinear there is that texel).
- one cross-colour lookup per pixel (the better pair's other frame, both frames' colour stacked in
  one image) instead of one per direction.
- the shading decisions are materialised before the per-channel colour selects (fused, XLA recomputes
  them per channel).
- extra seeds (``extra_seeds="where_needed"``): the first enabled seed runs everywhere and every pixel
  is shaded from it; the others run only where its two searches did not both converge on the same
  surface, compacted in pixel order and processed in trips of a fixed number of pixels
  (``extra_chunk``) of a loop whose trip count is the need count rounded up; each trip re-shades its
  pixels with their best hits and writes them over the frame. Shading is per pixel, so this equals
  shading the merged hits. Static shapes throughout: nothing recompiles because the content or the
  need count of a frame changed.
- optional nearest flow lookups for the first ``nearest_iterations`` iterations (the last one
  stays bilinear).
- the interval's buffers are packed once (``pack_fn``); each B-frame is one call of a compiled program
  (``frame_fn``; one for an interval's first frame, one for the frames after it: ``seed_plan``), the
  latest-frame displacement passed on as device arrays (``interval_fn``; why not one ``lax.scan``:
  ``_IntervalCall``).
- the seed plan (``seed_plan``): an interval's first frame leaves out the latest seed (there the plain
  seed's duplicate); ``latest_first`` runs the latest seed first, with its own iteration count.
- optional coarse-to-fine start (``coarse_levels`` > 0, ``reproject.coarse``): the first seed starts at
  the fixed point solved on the flows downsampled by 2^k and finishes in ``coarse_finish_iterations``.
- optional coarse-only search (``coarse_only``, ``reproject.coarse_search``): every seed, iteration and
  residual test at 1/2^k, then one full-resolution lookup per direction at the upsampled solution; the
  pixels that fail there (``needs_full``) run the full search in the extra-seed pass's trips. With
  ``coarse_near_only`` one lookup per pixel, in the I-frame nearer in time, where the coarse level's two
  directions agree (``_near_only``).

The measured timings of this kernel and of the choices above: docs/results.

Every traced compile of the B-frame program increments ``TRACES["interval"]``, of the packing ``TRACES["pack"]``
(tests count them).
"""
from __future__ import annotations

import collections
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from frames.compaction import compaction
from frames.fusion import materialize

from . import coarse, coarse_search
from .blend import Shading, classify, compose, depth_agree, pair_forward, silhouette_mask
from .params import SearchParams
from .sample import nearest_flat, pixel_centers, window, window_image, window_lerp, window_nearest_index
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
    """One interval's inputs, laid out for the lookups (built once per interval). Images are padded to at
    least 2 x 2 (``sample.window_image``); ``*_flat`` are the unpadded (N, C) views."""

    flow_f: jnp.ndarray  # (H', W', 2) frame t's forward flow xy (window gathers)
    flow_b: jnp.ndarray  # (H', W', 2) frame t + 1's backward flow xy
    flat_f: jnp.ndarray  # (N, 2) the same flows, flat (the pixel-centre reads, nearest steps)
    flat_b: jnp.ndarray
    near_f: jnp.ndarray  # (N, 2) depth, flow z of frame t (nearest)
    near_b: jnp.ndarray  # (N, 2) of frame t + 1
    colors: jnp.ndarray  # (2 H', W', 3) frame t's colour, then frame t + 1's (window gathers)
    colors_flat: jnp.ndarray  # (2N, 3) the same, flat (nearest colour filter)
    p: jnp.ndarray  # (N, 2) pixel centres

    @property
    def rows(self) -> int:
        """H': the row offset of frame t + 1 in ``colors``."""
        return self.flow_f.shape[0]


def buffers(rgb0, z0, vf, rgb1, z1, vb) -> Buffers:
    h, w = z0.shape
    n = h * w
    img = window_image
    return Buffers(img(vf[..., :2]), img(vb[..., :2]), vf[..., :2].reshape(n, 2), vb[..., :2].reshape(n, 2),
                   jnp.stack([z0, vf[..., 2]], -1).reshape(n, 2), jnp.stack([z1, vb[..., 2]], -1).reshape(n, 2),
                   jnp.concatenate([img(rgb0), img(rgb1)], 0),
                   jnp.concatenate([rgb0.reshape(n, 3), rgb1.reshape(n, 3)], 0),
                   pixel_centers(h, w, rgb0.dtype).reshape(n, 2))


class Frame(NamedTuple):
    """One I-frame's side of the buffers, as a search reads it."""

    flow: jnp.ndarray  # (H', W', 2)
    flat: jnp.ndarray  # (N, 2)
    near: jnp.ndarray  # (N, 2) depth, flow z
    other_flat: jnp.ndarray  # (N, 2) the other direction's flow (dual seed)
    row: int  # this frame's first row in ``Buffers.colors``


def sides(buf: Buffers) -> tuple[Frame, Frame]:
    return (Frame(buf.flow_f, buf.flat_f, buf.near_f, buf.flat_b, 0),
            Frame(buf.flow_b, buf.flat_b, buf.near_b, buf.flat_f, buf.rows))


def final_lookup(fr: Frame, buf: Buffers, h, w, p, q, s, color_filter: str, refine: bool = False) -> Hit:
    """The four texels around q, fetched once: residual, extrapolated depth, colour, flow at q.

    One window of corner indices (materialised once, ``materialize``) serves the flow's and the colour's
    window gathers (bilinear) and the gather of depth and flow z at the nearest corner (the same texel
    as ``nearest``: the corner right where fu >= 0.5, down where fv >= 0.5). ``refine``: the colour is
    read at q' = p - s V[q] instead, the fixed-point step the flow lookup already paid for (a window of
    its own for the colour, no extra flow fetch; the residual and depth stay q's, the hit's position is
    q'): within eps1 a start off the fixed point by d lands about s |dV/dq| d from it."""
    win = materialize(window(h, w, q), s)
    vq = window_lerp(fr.flow, win)
    k_near = window_nearest_index(w, win)
    near = fr.near[k_near]
    if refine:
        vq, near = materialize((vq, near), s)
        d = q + s * vq - p
        q_col = q - d
        win_col = materialize(window(h, w, q_col), s)
        k_col = window_nearest_index(w, win_col)
    else:
        q_col, win_col, k_col = q, win, k_near
    if color_filter == "bilinear":
        color = window_lerp(buf.colors, win_col._replace(i0=win_col.i0 + fr.row))
    else:
        color = buf.colors_flat[k_col + (0 if fr.row == 0 else h * w)]
    vq, color, near = materialize((vq, color, near), s)
    d = q + s * vq - p
    inside = (q[..., 0] >= 0) & (q[..., 0] < w) & (q[..., 1] >= 0) & (q[..., 1] < h)
    e = jnp.where(inside, jnp.hypot(d[..., 0], d[..., 1]), jnp.inf)
    return Hit(q_col, e, near[..., 0] + s * near[..., 1], inside, color, vq)


def iterate(fr: Frame, h, w, p, s, q, n_nearest: int, n_bilinear: int):
    """The fixed-point iteration q <- p - s V[q].xy: ``n_nearest`` nearest steps, then ``n_bilinear`` bilinear."""
    q = jax.lax.fori_loop(0, n_nearest, lambda _, q: p - s * nearest_flat(fr.flat, h, w, q), q)
    return jax.lax.fori_loop(0, n_bilinear, lambda _, q: p - s * window_lerp(fr.flow, window(h, w, q)), q)


class Latest(NamedTuple):
    """The latest seed's inputs: the previous B-frame's displacements p - q (N, 2) and their scales
    (alpha / alpha' forward, (1 - alpha) / (1 - alpha') backward; 0 for an interval's first frame)."""

    disp_f: jnp.ndarray
    disp_b: jnp.ndarray
    sf: jnp.ndarray
    sb: jnp.ndarray


class SeedPlan(NamedTuple):
    """Which seeds run where (static): ``first`` at every pixel (``first_iterations`` iterations for a
    latest seed run first), ``rest`` only where the first pass's searches did not both converge on one
    surface (``extra_seeds="where_needed"``; empty with "everywhere", where ``first`` holds them all);
    ``keep_first``: the first pass's hit is a candidate beside ``rest`` (not with ``coarse_only``, whose
    full search is the default's own: a coarse start can settle on a spurious fixed point of the
    bilinear flow at an edge, which a nearer-surface rule would then prefer)."""

    first: tuple
    rest: tuple
    first_iterations: int
    keep_first: bool = True


def seed_plan(params: SearchParams, chained: bool) -> SeedPlan:
    """The seeds of a B-frame. Without a previous B-frame (``chained`` False) the latest seed is p itself,
    the plain seed's duplicate (its hit equals plain's and loses every tie), so it is left out where plain
    runs: the same frame, one search fewer. ``params.latest_first`` with a previous B-frame: the
    latest seed first, with ``params.latest_iterations`` iterations, plain and dual where needed."""
    kinds = [k for k in SEED_KINDS if getattr(params, k)]
    coarse_start = params.coarse_levels and not params.coarse_only
    if not chained and "plain" in kinds and "latest" in kinds and not coarse_start:
        kinds.remove("latest")
    if params.coarse_only:  # every seed at the coarse level, and all of them again where the full search runs
        first = tuple(kinds) if params.coarse_all_seeds or "plain" not in kinds else ("plain",)
        return SeedPlan(first, tuple(kinds), params.iterations, keep_first=False)
    m = params.iterations
    if chained and params.latest_first:
        kinds = ["latest"] + [k for k in kinds if k != "latest"]
        m = params.latest_iterations
    if params.coarse_levels:  # the first seed's start replaced by the coarse solution: the pixel itself is latest's
        m = params.coarse_finish_iterations
    if params.extra_seeds != "where_needed":
        return SeedPlan(tuple(kinds), (), params.iterations)
    return SeedPlan(tuple(kinds[:1]), tuple(kinds[1:]), m)


def _search(kind, fr: Frame, buf: Buffers, h, w, idx, s, disp, scale, params: SearchParams, m: int) -> Hit:
    """Search of seed ``kind`` with ``m`` iterations in the I-frame ``fr`` at pixels ``idx`` (None: all)."""
    pp = buf.p if idx is None else buf.p[idx]
    n_near = min(params.nearest_iterations, max(m - 1, 0))
    at = (lambda a: a) if idx is None else (lambda a: a[idx])
    if kind == "plain" and m >= 1:  # q_1 = p - s V[p]: the texel at the pixel centre, no interpolation
        q = iterate(fr, h, w, pp, s, pp - s * at(fr.flat), max(n_near - 1, 0), m - max(n_near, 1))
    else:
        if kind == "plain":
            q0 = pp
        elif kind == "dual":  # p + s * V_other[p].xy (other direction's flow at the pixel centre)
            q0 = pp + s * at(fr.other_flat)
        else:  # latest: p - scale * d'; coarse: the same with the coarse solution's p - q_0, scale 1
            q0 = pp - scale * at(disp)
        q = iterate(fr, h, w, pp, s, q0, n_near, m - n_near)
    return final_lookup(fr, buf, h, w, pp, q, s, params.color_filter)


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


def first_pass(buf: Buffers, h, w, a, lat: Latest, params: SearchParams, plan: SeedPlan) -> tuple[Hit, Hit]:
    """Forward and backward hits of the plan's first seeds (every seed with extra_seeds="everywhere")."""
    ff, fb = sides(buf)
    m = plan.first_iterations
    if params.coarse_levels:  # one first seed, started at the coarse solution
        return tuple(_search("coarse", fr, buf, h, w, None, s, _coarse_start(fr, h, w, s, params), 1.0, params, m)
                     for fr, s in ((ff, a), (fb, 1.0 - a)))
    fwd = _best([_search(k, ff, buf, h, w, None, a, lat.disp_f, lat.sf, params, m) for k in plan.first], params)
    bwd = _best([_search(k, fb, buf, h, w, None, 1.0 - a, lat.disp_b, lat.sb, params, m) for k in plan.first], params)
    return fwd, bwd


def _coarse_start(fr: Frame, h, w, s, params: SearchParams) -> jnp.ndarray:
    """(N, 2) p - q_0 of the coarse-level fixed point in the I-frame ``fr`` (``reproject.coarse``)."""
    return coarse.start_displacement(fr.flat.reshape(h, w, 2), fr.near[:, 0].reshape(h, w), s, params.coarse_levels,
                                     params.iterations, params.eps2)


def needs_extra(fwd: Hit, bwd: Hit, params: SearchParams) -> jnp.ndarray:
    """(N,) pixels whose first-seed searches did not both converge on the same surface."""
    cf = fwd.inside & (fwd.residual < params.eps1)
    cb = bwd.inside & (bwd.residual < params.eps1)
    return ~(cf & cb & depth_agree(fwd.depth, bwd.depth, params.eps2))


def coarse_only_pass(buf: Buffers, h, w, a, lat: Latest, params: SearchParams, plan: SeedPlan) -> tuple[Hit, Hit, jnp.ndarray]:
    """(forward hit, backward hit, pixels that need the full search) of the coarse-only search: every seed
    of ``plan.first`` on the 2^k-downsampled flows (``coarse_search.search``), then one final lookup per
    direction at the winner's upsampled position."""
    k = params.coarse_levels
    f = 2 ** k
    hc, wc = coarse.coarse_shape(h, w, k)
    ff, fb = sides(buf)
    # xy and flow z of the nearest surface per block, with its depth
    down = lambda fr: coarse.downsample(jnp.concatenate([fr.flat, fr.near[:, 1:]], -1).reshape(h, w, 3),
                                        fr.near[:, 0].reshape(h, w), k, params.eps2)
    (vf, zf), (vb, zb) = down(ff), down(fb)
    # into buffers of their own: a slice or stack fused into the coarse gathers' operands runs in every one
    cs = materialize(coarse_search.sides(vf[..., :2], jnp.stack([zf, vf[..., 2]], -1), vb[..., :2],
                                         jnp.stack([zb, vb[..., 2]], -1)), a)
    chs, starts = [], []
    for side, s, disp, scale in ((cs[0], a, lat.disp_f, lat.sf), (cs[1], 1.0 - a, lat.disp_b, lat.sb)):
        lat_c = (coarse_search.block_mean(disp.reshape(h, w, 2), k) / f).reshape(hc * wc, 2)
        chs.append(coarse_search.search(side, hc, wc, s, plan.first, params.iterations, lat_c, scale, params.eps1, params.eps2))
        starts.append(materialize(buf.p - f * coarse.upsample(chs[-1].disp.reshape(hc, wc, 2), k, h, w).reshape(h * w, 2), s))
    if params.coarse_near_only:
        return _near_only(buf, h, w, a, chs, starts, params)
    hits = [final_lookup(fr, buf, h, w, buf.p, q0, s, params.color_filter, refine=True)
            for fr, s, q0 in ((ff, a, starts[0]), (fb, 1.0 - a, starts[1]))]
    conv = [coarse_search.to_pixels(coarse_search.dilate(ch.converged.reshape(hc, wc)).reshape(-1), k, h, w) for ch in chs]
    return hits[0], hits[1], materialize(needs_full(hits[0], hits[1], conv[0], conv[1], params), a)


def _near_only(buf: Buffers, h, w, a, chs, starts, params: SearchParams) -> tuple[Hit, Hit, jnp.ndarray]:
    """``coarse_near_only``: one full-resolution lookup, in the I-frame nearer in time (frame t for alpha <=
    1/2), where the block and its 8 neighbours converged on one surface in both directions at the coarse
    level; the other direction's hit there is the near one's at its landing position q + V[q] (its residual
    equal, so the blend takes the near pair: ``blend.classify``'s tie rule). Every other pixel, any whose
    near lookup fails, and any where the far frame's nearest depth at the near surface's landing position
    (one texel) is another surface, runs the full search."""
    k = params.coarse_levels
    hc, wc = coarse.coarse_shape(h, w, k)
    ff, fb = sides(buf)
    agree_c = chs[0].converged & chs[1].converged & depth_agree(chs[0].depth, chs[1].depth, params.eps2)
    inner = ~coarse_search.dilate(~agree_c.reshape(hc, wc))  # the block and all its neighbours agree
    agree = coarse_search.to_pixels(inner.reshape(-1), k, h, w)
    near_fwd = a <= 0.5

    def look(fr: Frame, far_depth, q0, s):  # the near hit, and the far frame's depth where its surface lands
        hit = final_lookup(fr, buf, h, w, buf.p, q0, s, params.color_filter, refine=True)
        return hit, nearest_flat(far_depth, h, w, hit.pos + hit.vq)

    near, z_land = jax.lax.cond(near_fwd, lambda: look(ff, buf.near_b[:, 0], starts[0], a),
                                lambda: look(fb, buf.near_f[:, 0], starts[1], 1.0 - a))
    far = near._replace(pos=near.pos + near.vq)  # where the near surface lands in the far frame: its q there
    pick = lambda x, y: Hit(*(jnp.where(near_fwd, u, v) for u, v in zip(x, y)))  # noqa: E731
    fwd, bwd = pick(near, far), pick(far, near)
    # the far frame shows the same surface where the near one's lands (an occluder arriving or leaving: no)
    ok = near.inside & (near.residual < params.eps1) & agree & depth_agree(near.depth, z_land, params.eps2)
    return fwd, bwd, materialize(~ok, a)


def needs_full(fwd: Hit, bwd: Hit, coarse_f, coarse_b, params: SearchParams) -> jnp.ndarray:
    """(N,) pixels of the coarse-only search that run the full search: ``needs_extra``, less those where one
    direction converged at full resolution and the other failed at both levels (``coarse_f`` / ``coarse_b``:
    the pixel's block or a neighbour converged at the coarse level), a disocclusion both levels agree on."""
    cf = fwd.inside & (fwd.residual < params.eps1)
    cb = bwd.inside & (bwd.residual < params.eps1)
    agreed_miss = (cf & ~cb & ~coarse_b) | (cb & ~cf & ~coarse_f)
    return needs_extra(fwd, bwd, params) & ~agreed_miss


#: The extra-seed pass runs on the pixels that need it, compacted in pixel order, in trips of a fixed
#: number of pixels (``extra_chunk``) of a loop whose trip count is the need count rounded up: static
#: shapes (a changing count never recompiles) and at most one trip's worth of wasted work.
EXTRA_CHUNK_MIN = 4096
EXTRA_CHUNKS = 64


def extra_chunk(n_pixels: int) -> int:
    """Pixels per trip of the extra-seed loop for an N-pixel frame: N / 64, at least 4096 (so a trip's
    fixed cost stays small against its work), rounded up to 64, at most N."""
    c = max(EXTRA_CHUNK_MIN, int(np.ceil(n_pixels / EXTRA_CHUNKS)))
    return int(min(n_pixels, 64 * int(np.ceil(c / 64))))


def shade_rows(buf: Buffers, h, w, a, fwd: Hit, bwd: Hit, params: SearchParams) -> Shading:
    """Visibility rules and colour of rows of hits (any leading shape (M,)): the hits' own colours and one
    cross-colour lookup per row. Per pixel: a row's result depends on its own two hits only."""
    n = h * w
    # the decisions once, into buffers: fused into the (M, 3) colour selects XLA recomputes them per channel
    vis = materialize(classify(fwd, bwd, a, params.eps1, params.eps2, params.fill), a)
    sel = pair_forward(vis)
    pos = jnp.where(sel[:, None], fwd.pos + fwd.vq, bwd.pos + bwd.vq)
    if params.color_filter == "bilinear":  # forward pair: frame t + 1's colour; backward pair: frame t's
        cross = window_lerp(buf.colors, materialize(window(h, w, pos, jnp.where(sel, buf.rows, 0)), a))
    else:
        cross = nearest_flat(buf.colors_flat, h, w, pos, jnp.where(sel, n, 0))
    cross = materialize(cross, a)  # one fused fetch, however many consumers
    sil = None
    if params.silhouettes != "nearer":  # blend.silhouette_mask: one nearest depth fetch per pixel in the other frame
        sil = silhouette_mask(vis, fwd.depth, bwd.depth, fwd.pos + fwd.vq, bwd.pos + bwd.vq, h, w, params.eps2,
                              lambda q: nearest_flat(buf.near_b[:, 0], h, w, q),
                              lambda q: nearest_flat(buf.near_f[:, 0], h, w, q))
    return compose(vis, a, fwd.color, bwd.color, cross, params.color_tol, sil, params.silhouettes == "mix")


class Merged(NamedTuple):
    """A frame's shading and final search positions, flat (N, ...)."""

    rgb: jnp.ndarray  # (N, 3)
    fail: jnp.ndarray  # (N,)
    source: jnp.ndarray  # (N,)
    pos_f: jnp.ndarray  # (N, 2) q^f
    pos_b: jnp.ndarray  # (N, 2) q^b


def extra_pass(buf: Buffers, h, w, a, lat: Latest, fwd: Hit, bwd: Hit, out: Merged, params: SearchParams,
               plan: SeedPlan, need=None) -> tuple[Merged, jnp.ndarray]:
    """(out, count): the plan's other seeds at the pixels ``need`` selects (default ``needs_extra``), each
    such pixel re-shaded with its best hits (``shade_rows``) and written over ``out`` (the first seeds' shading)."""
    if not plan.rest:
        return out, jnp.zeros((), jnp.int32)
    rest = plan.rest
    n = h * w
    c = extra_chunk(n)
    need = needs_extra(fwd, bwd, params) if need is None else need
    count = jnp.sum(need, dtype=jnp.int32)
    total = c * int(np.ceil(n / c))
    # the needed pixels in pixel order, then n (unused); frames.compaction's scan, cheaper here than a cumsum
    _, order = compaction(need, total)

    def trip(t, o: Merged) -> Merged:
        idx = jax.lax.dynamic_slice(order, (t * c,), (c,))
        ti = jnp.minimum(idx, n - 1)
        best = []
        for h0, fr, s, disp, scale in zip((fwd, bwd), sides(buf), (a, 1.0 - a), (lat.disp_f, lat.disp_b), (lat.sf, lat.sb)):
            cands = ([Hit(*(x[ti] for x in h0))] if plan.keep_first else []) + [
                _search(k, fr, buf, h, w, ti, s, disp, scale, params, params.iterations) for k in rest]
            best.append(materialize(_best(cands, params), s))  # else XLA fuses the seed choice into each consumer
        sh = shade_rows(buf, h, w, a, best[0], best[1], params)
        # written back by a scatter of the compacted rows (the unused slots' index n is dropped)
        put = lambda full, rows: full.at[idx].set(rows, mode="drop")
        return Merged(put(o.rgb, sh.rgb), put(o.fail, sh.fail), put(o.source, sh.source),
                      put(o.pos_f, best[0].pos), put(o.pos_b, best[1].pos))

    return jax.lax.fori_loop(0, (count + c - 1) // c, trip, out), count


def frame(buf: Buffers, h, w, a, lat: Latest, params: SearchParams, chained: bool = True) -> FrameOut:
    """One B-frame at alpha ``a`` with latest-seed inputs ``lat``; ``chained``: a previous B-frame's
    displacements are in ``lat`` (``seed_plan``)."""
    a = jnp.asarray(a, buf.p.dtype)
    plan = seed_plan(params, chained)
    need = None
    if params.coarse_only:
        fwd, bwd, need = coarse_only_pass(buf, h, w, a, lat, params, plan)
    else:
        fwd, bwd = first_pass(buf, h, w, a, lat, params, plan)
    sh = shade_rows(buf, h, w, a, fwd, bwd, params)
    out, count = extra_pass(buf, h, w, a, lat, fwd, bwd, Merged(sh.rgb, sh.fail, sh.source, fwd.pos, bwd.pos), params,
                            plan, need)
    return FrameOut(out.rgb.reshape(h, w, 3), out.fail.reshape(h, w), out.source.reshape(h, w),
                    jnp.mean(out.fail.astype(jnp.float32)), count, buf.p - out.pos_f, buf.p - out.pos_b)


class IntervalOut(NamedTuple):
    rgb: jnp.ndarray  # (K, H, W, 3)
    fail: jnp.ndarray  # (K, H, W)
    source: jnp.ndarray  # (K, H, W)
    fail_fraction: jnp.ndarray  # (K,)
    extra_count: jnp.ndarray  # (K,)


def _pack(rgb0, z0, vf, rgb1, z1, vb) -> Buffers:
    TRACES["pack"] += 1
    return buffers(rgb0, z0, vf, rgb1, z1, vb)


def _frame(buf: Buffers, a, disp_f, disp_b, sf, sb, h: int, w: int, params: SearchParams, chained: bool) -> FrameOut:
    TRACES["interval"] += 1
    return frame(buf, h, w, a, Latest(disp_f, disp_b, sf, sb), params, chained)


#: An interval's packed buffers: (rgb0, z0, vf, rgb1, z1, vb) -> Buffers, one program per frame size.
pack_fn = jax.jit(_pack)
#: One B-frame from packed buffers: (buf, alpha, disp_f, disp_b, scale_f, scale_b, h, w, params, chained) ->
#: FrameOut; one program per frame size, static params and ``chained`` (an interval's first frame, the
#: others), whatever alpha, n or the content.
frame_fn = jax.jit(_frame, static_argnames=("h", "w", "chained"))


@functools.lru_cache(maxsize=4)
def _no_displacement(n: int, dtype: str) -> jax.Array:
    """The first frame's latest-seed displacements (n, 2) of zeros (no previous B-frame): one immutable
    device array per frame size, not a new one per interval (each jnp.zeros is a dispatch)."""
    return jnp.zeros((n, 2), dtype)


class _IntervalCall:
    """All B-frames of an interval: the buffers packed once (``pack_fn``), then one ``frame_fn`` call per
    alpha, the latest-seed displacements passed from frame to frame as device arrays (no host round trip
    between frames); the frames' outputs moved to the host once, at the end, stacked (K, ...).

    Why a sequence of per-frame programs, not one ``lax.scan``: inside one program XLA's CPU backend
    fuses the buffers' concatenations into the gathers that read them and runs the same operations
    slower. The per-frame calls are fast only where glibc keeps their memory blocks on the heap
    (``frames.allocator``, which every command applies)."""

    def __call__(self, rgb0, z0, vf, rgb1, z1, vb, alphas, scales_f, scales_b, params: SearchParams) -> IntervalOut:
        h, w = np.shape(z0)
        buf = pack_fn(rgb0, z0, vf, rgb1, z1, vb)
        disp_f = disp_b = _no_displacement(int(h * w), jnp.result_type(rgb0).name)
        outs = []
        for i, (a, sf, sb) in enumerate(zip(np.asarray(alphas, np.float32), np.asarray(scales_f, np.float32),
                                            np.asarray(scales_b, np.float32))):
            o = frame_fn(buf, a, disp_f, disp_b, sf, sb, h=int(h), w=int(w), params=params, chained=i > 0)
            disp_f, disp_b = o.disp_f, o.disp_b
            outs.append((o.rgb, o.fail, o.source, o.fail_fraction, o.extra_count))
        host = jax.device_get(outs)
        return IntervalOut(*(np.stack(x) for x in zip(*host)))

    @staticmethod
    def clear_cache() -> None:
        pack_fn.clear_cache()
        frame_fn.clear_cache()


#: All B-frames of an interval: (rgb0, z0, vf, rgb1, z1, vb, alphas (K,), scales_f (K,), scales_b (K,), params)
#: -> IntervalOut of host arrays.
interval_fn = _IntervalCall()


def latest_scales(alphas) -> tuple[np.ndarray, np.ndarray]:
    """Latest-seed scales per frame (float64 ratios rounded once): alpha / alpha' forward,
    (1 - alpha) / (1 - alpha') backward; 0 for the first frame (no previous B-frame)."""
    sf = [0.0] + [a / b for a, b in zip(alphas[1:], alphas[:-1])]
    sb = [0.0] + [(1.0 - a) / (1.0 - b) for a, b in zip(alphas[1:], alphas[:-1])]
    return np.asarray(sf, np.float32), np.asarray(sb, np.float32)
