"""Visibility and shading of a B-frame from the forward and backward search results.

Per pixel p at t + alpha, with forward result (q^f, e^f, z^f) in frame t and backward result
(q^b, e^b, z^b) in frame t + 1 (see search.py):
- converged: e < eps1 (pixels) and q on the screen.
- same surface: z^f == z^b (covers both +inf) or |z^f - z^b| < eps2 * max(|z^f|, |z^b|); the
  test never forms inf - inf, and one infinite depth against a finite one is "different".
- both converged, same surface: the seed slide's blend, using the pair of the lower-residual
  direction (ties: forward for alpha <= 0.5, backward above, so alpha = 0 / 1 give I_t / I_{t+1}):
      forward:  (1 - alpha) I_t[q^f] + alpha I_{t+1}[q^f + V^f_t[q^f].xy]
      backward: (1 - alpha) I_t[q^b + V^b_{t+1}[q^b].xy] + alpha I_{t+1}[q^b]
- both converged, different surfaces: the nearer (smaller z) one alone, I_t[q^f] or I_{t+1}[q^b];
- colour consistency (``color_tol`` > 0; 0 switches it off): a blended pixel whose two colours
  c_t, c_{t+1} disagree, max over channels of |c_t - c_{t+1}| / sqrt(((c_t + c_{t+1}) / 2)^2 + 0.01)
  > color_tol, is marked failed (code COLOR_REJECTED) and keeps the blend in the compiled frame; a
  re-render callback then replaces it. Two converged searches on the same surface only follow the
  geometry: where the shading itself changed between the I-frames (a moving light's shadow edge or
  highlight, or the I-frames' own errors differing) the blend is wrong by up to half the difference.
  The test bounds that worst case in the relMSE metric's own terms (its + 0.01 regulariser), so
  color_tol = 2 * sqrt(r) keeps blended pixels whose worst-case relMSE is at most r.
- silhouette test (``silhouettes`` "reject" or "mix"): a pixel shown with one direction's colour alone (the
  nearer of two surfaces, or the only converged search) whose surface is missing from the other I-frame
  where its own motion puts it (that frame's nearest texel at q^f + V^f_t[q^f], resp. q^b + V^b_{t+1}[q^b],
  on the screen and farther, not the same surface by eps2). That is an edge crossing the pixel centre
  between the I-frames (the floor's front edge receding off a pixel as the camera moves): at t + alpha
  either surface may be the one seen, and "nearer wins" is a guess. A true occluder arriving over a pixel
  is seen in both I-frames at its own landing position, so it is kept. The hit's depth at t + alpha
  stands in for its depth at the other frame (an error of the depth change over the interval, well
  inside eps2 here). "reject": marked failed (code SILHOUETTE) for a re-render callback. "mix": shown
  as the shown surface's pair blended in time, (1 - alpha) I_t[q^f] + alpha I_{t+1}[q^f + V^f_t[q^f]]
  (forward; backward alike): what frame t shows there and what frame t + 1 shows where that surface
  went. With the crossing time uniform over the interval, the surface is seen at t + alpha with
  probability 1 - alpha (it is lost by t + 1), so this is the expected colour, the least-squares
  estimate (code SILHOUETTE_MIXED, not failed; at alpha = 1/2 a quarter of the squared error of the
  wrong guess, where nearer-wins makes it on half of such pixels). Its weakness: where the test fires
  although the shown surface is there (it does on the main job's moving box), the mix blends
  a wrong colour in that "reject" only costs a re-render for.
- one converged: that one alone; none: failed, filled by the fallback. Built in here are the
  "residual" fallback, the lower-residual direction's own colour, and "farther", the own colour of
  the direction whose search ended on the farther surface (ties by residual), for disocclusions; a
  caller's re-render callback is composited on the host (interpolate.py).
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from .sample import bilinear, nearest
from .search import SearchResult

# Codes of the ``source`` map: where each pixel's colour came from.
BLEND_FORWARD, BLEND_BACKWARD, ONLY_FORWARD, ONLY_BACKWARD, FAILED = 0, 1, 2, 3, 4
COLOR_REJECTED = 5  # both converged on the same surface, the colours disagree (color_tol): failed, blend kept
SILHOUETTE = 6  # shown from one direction whose surface the other I-frame lacks there (silhouettes="reject"): failed
SILHOUETTE_MIXED = 7  # the same pixels with silhouettes="mix": the shown surface's pair blended in time, not failed


class Shading(NamedTuple):
    rgb: jnp.ndarray  # (H, W, 3) linear radiance; failed pixels hold the residual fallback
    fail: jnp.ndarray  # (H, W) bool: neither search converged, or the blend's colours disagree (color_tol)
    source: jnp.ndarray  # (H, W) int32 code, see BLEND_FORWARD ... FAILED


def depth_agree(zf: jnp.ndarray, zb: jnp.ndarray, eps2) -> jnp.ndarray:
    """Same surface test |zf - zb| < eps2 * max(|zf|, |zb|), or zf == zb; NaN-free for infinite depths."""
    same = zf == zb
    diff = jnp.abs(jnp.where(same, 0.0, zf) - jnp.where(same, 0.0, zb))  # never inf - inf
    scale = jnp.maximum(jnp.abs(zf), jnp.abs(zb))
    tol = jnp.where(eps2 > 0, eps2 * jnp.where(jnp.isfinite(scale), scale, 0.0), 0.0)
    return same | (diff < tol)


def converged(res: SearchResult, eps1) -> jnp.ndarray:
    return res.inside & (res.residual < eps1)


class Visibility(NamedTuple):
    """Per-pixel decisions of the shading rules (module docstring), (H, W) bool each."""

    use_blend: jnp.ndarray  # both converged on the same surface
    only_f: jnp.ndarray  # forward colour alone
    only_b: jnp.ndarray  # backward colour alone
    fail: jnp.ndarray  # neither converged
    fwd_better: jnp.ndarray  # the blend uses the forward pair (lower residual; ties by alpha)
    pick_f: jnp.ndarray  # a failed pixel's fill takes the forward colour


def classify(fwd: SearchResult, bwd: SearchResult, alpha, eps1, eps2, fill: str = "residual") -> Visibility:
    """The visibility decisions of ``shade`` from the two searches."""
    a = jnp.asarray(alpha, fwd.pos.dtype)
    cf = converged(fwd, eps1)
    cb = converged(bwd, eps1)
    agree = depth_agree(fwd.depth, bwd.depth, eps2)
    tie_fwd = a <= 0.5
    fwd_better = (fwd.residual < bwd.residual) | ((fwd.residual == bwd.residual) & tie_fwd)
    both = cf & cb
    nearer_f = fwd.depth <= bwd.depth  # inf <= inf is True: harmless, equal depths agree anyway
    use_blend = both & agree
    only_f = (both & ~agree & nearer_f) | (cf & ~cb)
    only_b = (both & ~agree & ~nearer_f) | (cb & ~cf)
    fail = ~cf & ~cb
    if fill == "farther":  # inf > inf is False and inf == inf True: two background ends tie, residual decides
        pick_f = (fwd.depth > bwd.depth) | ((fwd.depth == bwd.depth) & fwd_better)
    else:
        pick_f = fwd_better
    return Visibility(use_blend, only_f, only_b, fail, fwd_better, pick_f)


def color_disagree(c_t, c_t1, color_tol) -> jnp.ndarray:
    """(...) bool: max over channels |c_t - c_t1| / sqrt(((c_t + c_t1) / 2)^2 + 0.01) > color_tol; all
    False for color_tol <= 0 (the test off). NaN-free for finite colours."""
    tol = jnp.asarray(color_tol, c_t.dtype)
    d = jnp.abs(c_t - c_t1) / jnp.sqrt(jnp.square(0.5 * (c_t + c_t1)) + 0.01)
    worst = d[..., 0]
    for c in range(1, d.shape[-1]):  # elementwise, not a reduction: XLA's CPU reduce over 3 lanes costs more than the rest
        worst = jnp.maximum(worst, d[..., c])
    return (tol > 0) & (worst > tol)


def missing_at_landing(z_hit, z_landing, landing_inside, eps2) -> jnp.ndarray:
    """(...) bool: the other I-frame shows something farther than the hit's surface at the hit's landing
    position (on the screen), not the same surface by eps2: that surface is absent there."""
    return landing_inside & (z_landing > z_hit) & ~depth_agree(z_hit, z_landing, eps2)


def silhouette_mask(vis: Visibility, fwd_depth, bwd_depth, land_f, land_b, height: int, width: int, eps2,
                    lookup_f, lookup_b) -> jnp.ndarray:
    """Pixels shown from one direction alone whose surface is missing from the other I-frame (module
    docstring). ``land_*``: landing positions q + V[q].xy of each direction's hit in the other frame;
    ``lookup_f(pos)`` / ``lookup_b(pos)``: nearest depth of frame t + 1 / frame t there (one gather each)."""
    use_f = vis.only_f
    land = jnp.where(use_f[..., None], land_f, land_b)
    z_land = jnp.where(use_f, lookup_f(land), lookup_b(land))
    x, y = land[..., 0], land[..., 1]
    inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
    z_hit = jnp.where(use_f, fwd_depth, bwd_depth)
    return (vis.only_f | vis.only_b) & missing_at_landing(z_hit, z_land, inside, eps2)


def pair_forward(vis: Visibility) -> jnp.ndarray:
    """(...) bool: the pixel's colour pair is the forward one (I_t[q^f], I_{t+1}[q^f + V^f_t[q^f]]): the
    better pair where the two searches blend, the shown direction's pair where one is shown alone (a
    mixed silhouette reads it), backward elsewhere (unread)."""
    return jnp.where(vis.use_blend, vis.fwd_better, vis.only_f)


def compose(vis: Visibility, alpha, c0_f, c1_b, cross, color_tol=0.0, silhouette=None, mix_silhouettes: bool = False) -> Shading:
    """The B-frame colour from the decisions and three colours per pixel: I_t[q^f], I_{t+1}[q^b] and
    ``cross`` = I_{t+1}[q^f + V^f_t[q^f]] where :func:`pair_forward`, else I_t[q^b + V^b_{t+1}[q^b]]
    (only the blend and a mixed silhouette read it, so one lookup per pixel serves both pairs).
    ``color_tol`` > 0: blended pixels whose pair of colours disagree (:func:`color_disagree`) are
    marked failed (source COLOR_REJECTED) and keep the blend's colour. ``silhouette`` (bool, optional;
    :func:`silhouette_mask`): those pixels are marked failed (source SILHOUETTE) and keep their colour,
    or with ``mix_silhouettes`` show their pair blended in time (source SILHOUETTE_MIXED, not failed)."""
    a = jnp.asarray(alpha, c0_f.dtype)
    w = lambda m: m[..., None]
    pf = pair_forward(vis)
    c_t = jnp.where(w(pf), c0_f, cross)  # the pair's frame-t colour
    c_t1 = jnp.where(w(pf), cross, c1_b)  # and its frame-(t + 1) colour
    blend = (1.0 - a) * c_t + a * c_t1
    rejected = vis.use_blend & color_disagree(c_t, c_t1, color_tol)
    sil = jnp.zeros_like(vis.fail) if silhouette is None else (silhouette & (vis.only_f | vis.only_b))
    fallback = jnp.where(w(vis.pick_f), c0_f, c1_b)
    rgb = jnp.where(w(vis.use_blend), blend, jnp.where(w(vis.only_f), c0_f, jnp.where(w(vis.only_b), c1_b, fallback)))
    if mix_silhouettes:
        rgb = jnp.where(w(sil), blend, rgb)
    source = jnp.select(
        [rejected, sil, vis.use_blend & vis.fwd_better, vis.use_blend, vis.only_f, vis.only_b],
        [COLOR_REJECTED, SILHOUETTE_MIXED if mix_silhouettes else SILHOUETTE, BLEND_FORWARD, BLEND_BACKWARD,
         ONLY_FORWARD, ONLY_BACKWARD],
        FAILED,
    ).astype(jnp.int32)
    return Shading(rgb=rgb, fail=vis.fail | rejected | (sil & (not mix_silhouettes)), source=source)


class IFrameSide(NamedTuple):
    """One I-frame as the shading reads it, with the search that ended in it: frame t with the
    forward search, or frame t + 1 with the backward one."""

    rgb: jnp.ndarray  # (H, W, 3) linear radiance
    depth: jnp.ndarray | None  # (H, W) view depth; needed only for silhouettes != "nearer"
    flow: jnp.ndarray  # (H, W, C) motion flow to the other I-frame (V^f_t, resp. V^b_{t+1}); .xy in pixels
    search: SearchResult  # the search of this direction (q^f in frame t, resp. q^b in frame t + 1)


def shade(t: IFrameSide, t1: IFrameSide, alpha, params) -> Shading:
    """Combine the two searches into the B-frame colour (see module docstring). ``params``: the search
    settings (reproject.params.SearchParams; reads eps1, eps2, color_filter, fill, color_tol, silhouettes)."""
    rgb0, z0, vf, fwd = t
    rgb1, z1, vb, bwd = t1
    eps2 = params.eps2
    look = bilinear if params.color_filter == "bilinear" else nearest
    vis = classify(fwd, bwd, alpha, params.eps1, eps2, params.fill)
    c0_f = look(rgb0, fwd.pos)  # I_t[q^f]
    c1_b = look(rgb1, bwd.pos)  # I_{t+1}[q^b]
    c1_f = look(rgb1, fwd.pos + bilinear(vf[..., :2], fwd.pos))  # I_{t+1}[q^f + V^f_t[q^f]]
    c0_b = look(rgb0, bwd.pos + bilinear(vb[..., :2], bwd.pos))  # I_t[q^b + V^b_{t+1}[q^b]]
    sil = None
    if params.silhouettes != "nearer":
        if z0 is None or z1 is None:
            raise ValueError(f"silhouettes={params.silhouettes!r} needs both I-frames' depths z0, z1")
        h, w = z0.shape
        land_f = fwd.pos + bilinear(vf[..., :2], fwd.pos)
        land_b = bwd.pos + bilinear(vb[..., :2], bwd.pos)
        sil = silhouette_mask(vis, fwd.depth, bwd.depth, land_f, land_b, h, w, eps2,
                              lambda q: nearest(z1, q), lambda q: nearest(z0, q))
    return compose(vis, alpha, c0_f, c1_b, jnp.where(pair_forward(vis)[..., None], c1_f, c0_b), params.color_tol, sil,
                   params.silhouettes == "mix")
