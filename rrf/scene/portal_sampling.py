"""The environment's direct light sampled through portals (rrf.scene.portals), in proportion to
the environment's luminance there (portal-masked environment sampling, after Bitterli et al. 2015).

Each portal keeps a table of the environment over its rectified angles ``(alpha, beta) =
(atan(du / dm), atan(dv / dm))`` of an outgoing direction with components ``du``, ``dv`` along its
edges and ``dm`` along its outward normal: per cell, the luminance (floored) times the solid angle
per unit of those angles. From any point inside, the directions through a rectangle form an
axis-aligned rectangle of rectified angles, so its summed-area table gives the light through each
portal (which picks the portal) and a direction is drawn by alpha's marginal and the chosen column's
conditional, from the pixel's stratified sample. :func:`direction_pdf` is the resulting solid-angle
density of any direction (0 where it passes through no portal, below the point's horizon, or for
points outside every portal's plane), which the BSDF strategy's multiple importance sampling weight
uses (rrf.scene.lights): the BSDF strategy still covers every other direction, so light through an
undeclared opening is still counted, with the BSDF sample's noise.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rrf.scene.portals import Portal

#: Cells per axis of a portal's table of the environment over its rectified directions.
TABLE_CELLS = 512
#: The tables' floor, as a share of the environment's mean luminance: every direction through a
#: portal keeps a positive density, wherever the environment is dark.
TABLE_FLOOR = 0.01
_TABLES: dict = {}  # (id(emitter), portal keys) -> (emitter, its PortalTables), built once


@dataclass(frozen=True)
class PortalTables:
    """Dr.Jit Float arrays of every portal's table, concatenated portal after portal, ``N = cells``:
    ``f`` the environment's luminance times the solid angle per unit of rectified angles, per cell
    (``N^2`` per portal, cell ``(i, j)`` of angles ``alpha``, ``beta`` at ``i * N + j``); ``sat`` its
    summed-area table over cell corners (``(N + 1)^2`` per portal, in units of f * rad^2); ``col``
    each column's cumulative sum along ``beta`` (``N * (N + 1)`` per portal, f * rad)."""

    f: object
    sat: object
    col: object
    cells: int


def _frame(p: Portal) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit vectors (u, v, out) of a portal: along its edges, and its normal out of the room."""
    return p.edge_u / np.linalg.norm(p.edge_u), p.edge_v / np.linalg.norm(p.edge_v), -p.normal


def _jacobian(du, dv, dm):
    """Solid angle per unit of rectified angles (alpha, beta) = (atan(du/dm), atan(dv/dm)) of a unit
    direction with components (du, dv, dm) in the portal's frame: (dm^2 + du^2)(dm^2 + dv^2) / dm."""
    return (dm * dm + du * du) * (dm * dm + dv * dv) / dm


def _portal_table(mi, emitter, portal: Portal, n: int) -> np.ndarray:
    """(n, n) float64: the environment's luminance (floored, :data:`TABLE_FLOOR`) times the Jacobian
    over the rectified angles of the directions out through ``portal``'s plane, 2 x 2 samples a cell."""
    import drjit as dr

    eu, ev, out = _frame(portal)
    g = -0.5 * np.pi + (np.arange(2 * n) + 0.5) * np.pi / (2 * n)
    a, b = np.meshgrid(g, g, indexing="ij")
    d = np.tan(a)[..., None] * eu + np.tan(b)[..., None] * ev + out
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    sky = dr.zeros(mi.SurfaceInteraction3f, d.shape[0] * d.shape[1])
    sky.wi = -mi.Vector3f(*(mi.Float(np.ascontiguousarray(d[..., c].ravel(), np.float32)) for c in range(3)))
    rgb = np.broadcast_to(np.array(emitter.eval(sky, True), np.float64).reshape(3, -1), (3, a.size)).T  # constant: width 1
    lum = np.maximum(rgb @ np.array([0.2126, 0.7152, 0.0722]), 0.0).reshape(2 * n, 2 * n)
    jac = _jacobian(d @ eu, d @ ev, d @ out)
    lum += TABLE_FLOOR * float((lum * jac).sum() / jac.sum())
    return (lum * jac).reshape(n, 2, n, 2).mean(axis=(1, 3))


def portal_tables(mi, emitter, portals) -> PortalTables:
    """The tables of ``portals`` under ``emitter`` (:class:`PortalTables`), built once per pair."""
    key = (id(emitter), tuple(tuple(map(tuple, p.describe())) for p in portals))
    if key not in _TABLES:
        n, cell = TABLE_CELLS, np.pi / TABLE_CELLS
        f, sat, col = [], [], []
        for p in portals:
            t = _portal_table(mi, emitter, p, n)
            s = np.zeros((n + 1, n + 1))
            s[1:, 1:] = np.cumsum(np.cumsum(t, 0), 1) * cell * cell
            c = np.zeros((n, n + 1))
            c[:, 1:] = np.cumsum(t, 1) * cell
            f.append(t.ravel()), sat.append(s.ravel()), col.append(c.ravel())
        flat = [mi.Float(np.concatenate(x).astype(np.float32)) for x in (f, sat, col)]
        if len(_TABLES) > 8:
            _TABLES.clear()
        _TABLES[key] = (emitter, PortalTables(*flat, n))
    return _TABLES[key][1]


class _Local:
    """A portal seen from points ``x`` with (viewer-side, unit) normals ``n``: their height above its
    plane ``h`` (inside: > 0) and the rectified-angle rectangle [a0, a1] x [b0, b1] of the directions
    out through it, clipped to the bounding rectangle of those above the points' horizon (a surface
    that only reflects gets nothing from below it; an axis-aligned wall's horizon clips exactly)."""

    def __init__(self, mi, p: Portal, x, n):
        import drjit as dr

        eu, ev, out = _frame(p)
        r = x - mi.Point3f(*[float(c) for c in p.corner])
        self.h = dr.dot(r, _vec(mi, p.normal))
        hs = dr.maximum(self.h, 1e-12)
        xu, xv = dr.dot(r, _vec(mi, eu)), dr.dot(r, _vec(mi, ev))
        w, ht = float(np.linalg.norm(p.edge_u)), float(np.linalg.norm(p.edge_v))
        s0, s1, t0, t1 = -xu / hs, (w - xu) / hs, -xv / hs, (ht - xv) / hs
        # above the horizon: nu s + nv t + nm > 0 for the direction (s, t, 1) in (eu, ev, out)
        nu, nv, nm = dr.dot(n, _vec(mi, eu)), dr.dot(n, _vec(mi, ev)), dr.dot(n, _vec(mi, out))
        s0, s1 = _clip_range(s0, s1, nu, -nm - dr.maximum(nv * t0, nv * t1))
        t0, t1 = _clip_range(t0, t1, nv, -nm - dr.maximum(nu * s0, nu * s1))
        self.a0, self.a1 = dr.atan(s0), dr.atan(s1)
        self.b0, self.b1 = dr.atan(t0), dr.atan(t1)


def _clip_range(lo, hi, coef, rhs):
    """[lo, hi] cut to where ``coef * s > rhs``; an empty cut as lo = hi."""
    import drjit as dr

    bound = rhs / dr.select(coef == 0, 1.0, coef)
    lo2 = dr.select(coef > 0, dr.maximum(lo, bound), lo)
    hi2 = dr.select(coef < 0, dr.minimum(hi, bound), hi)
    lo2 = dr.select((coef == 0) & (rhs >= 0), hi, lo2)  # no s of the range is above the horizon
    lo2 = dr.minimum(lo2, hi2)
    return lo2, dr.maximum(hi2, lo2)


def _vec(mi, v):
    return mi.Vector3f(*[float(c) for c in v])


def _grid(mi, angle, n: int):
    """(cell index clipped to [0, n - 1], continuous grid coordinate in [0, n]) of rectified angles."""
    import drjit as dr

    g = dr.clip((angle + 0.5 * np.pi) * (n / np.pi), 0.0, float(n))
    return mi.UInt32(dr.minimum(dr.floor(g), n - 1)), g


def _cumulative(mi, tab: PortalTables, k: int, a, b):
    """The table's integral over [-pi/2, a] x [-pi/2, b] (bilinear in the summed-area table: exact
    for the piecewise constant table)."""
    import drjit as dr

    n = tab.cells
    i, ga = _grid(mi, a, n)
    j, gb = _grid(mi, b, n)
    fa, fb = ga - mi.Float(i), gb - mi.Float(j)
    k = k * (n + 1) ** 2 + i * (n + 1) + j
    s00, s01 = dr.gather(mi.Float, tab.sat, k), dr.gather(mi.Float, tab.sat, k + 1)
    s10, s11 = dr.gather(mi.Float, tab.sat, k + n + 1), dr.gather(mi.Float, tab.sat, k + n + 2)
    return s00 + fa * (s10 - s00) + fb * (s01 - s00) + fa * fb * (s11 - s10 - s01 + s00)


def _strip(mi, tab, k: int, loc: _Local, a):
    """The table's integral over [-pi/2, a] x [b0, b1] of ``loc``."""
    return _cumulative(mi, tab, k, a, loc.b1) - _cumulative(mi, tab, k, a, loc.b0)


def _rect_integral(mi, tab, k: int, loc: _Local):
    """The table's integral over [a0, a1] x [b0, b1] of ``loc``: the environment's light (luminance,
    floored) through portal ``k`` seen from ``loc``'s points."""
    return _strip(mi, tab, k, loc, loc.a1) - _strip(mi, tab, k, loc, loc.a0)


def _column(mi, tab, k: int, i, b):
    """Column ``i``'s cumulative sum of the table along beta up to rectified angle ``b``."""
    import drjit as dr

    n = tab.cells
    j, gb = _grid(mi, b, n)
    k = k * n * (n + 1) + i * (n + 1) + j
    lo, hi = dr.gather(mi.Float, tab.col, k), dr.gather(mi.Float, tab.col, k + 1)
    return lo + (gb - mi.Float(j)) * (hi - lo)


def _invert(mi, n: int, lo_idx, hi_idx, target, cum, edge):
    """Rectified angle where the increasing piecewise linear ``cum`` (linear inside each cell) reaches
    ``target``: a bisection over the cells lo_idx..hi_idx (``edge(i)``: the angle where cell i starts,
    clipped to the range), then the linear solve inside the cell found."""
    import drjit as dr

    lo, hi = mi.UInt32(lo_idx), mi.UInt32(hi_idx)
    for _ in range(int(np.ceil(np.log2(n))) + 1):
        go = lo < hi
        mid = (lo + hi + 1) // 2
        below = cum(edge(mid)) <= target
        lo = dr.select(go & below, mid, lo)
        hi = dr.select(go & ~below, mid - 1, hi)
    x0, x1 = edge(lo), edge(lo + 1)
    c0, c1 = cum(x0), cum(x1)
    t = dr.clip((target - c0) / dr.maximum(c1 - c0, 1e-30), 0.0, 1.0)
    return x0 + t * (x1 - x0)


def _sample_one(mi, tab, k: int, loc: _Local, u, total):
    """A rectified-angle pair (a, b) inside ``loc``'s rectangle (``total``: the table's integral over
    it) with density proportional to the table: alpha by its marginal, beta by the chosen column's
    conditional."""
    import drjit as dr

    n, cell = tab.cells, np.pi / tab.cells
    start = _strip(mi, tab, k, loc, loc.a0)
    edge_a = lambda i: dr.clip(-0.5 * np.pi + mi.Float(i) * cell, loc.a0, loc.a1)  # noqa: E731
    a = _invert(mi, n, _grid(mi, loc.a0, n)[0], _grid(mi, loc.a1, n)[0], start + u.x * total,
                lambda x: _strip(mi, tab, k, loc, x), edge_a)
    i = _grid(mi, a, n)[0]
    c0 = _column(mi, tab, k, i, loc.b0)
    target = c0 + u.y * (_column(mi, tab, k, i, loc.b1) - c0)
    edge_b = lambda j: dr.clip(-0.5 * np.pi + mi.Float(j) * cell, loc.b0, loc.b1)  # noqa: E731
    b = _invert(mi, n, _grid(mi, loc.b0, n)[0], _grid(mi, loc.b1, n)[0], target,
                lambda x: _column(mi, tab, k, i, x), edge_b)
    return a, b


def sample_direction(mi, tab: PortalTables, portals, x, n, u):
    """Unit directions (Vector3f) from points ``x`` (viewer-side normals ``n``, :class:`_Local`) out
    through the portals, picked by ``u`` (Point2f
    in [0, 1)^2, the pixel's stratified sample): a portal in proportion to the environment's light
    through it (its table's integral over what ``x`` sees of it), then a direction through it in
    proportion to the environment's luminance (its table; ``u.x`` along alpha, ``u.y`` along beta)."""
    import drjit as dr

    locs = [_Local(mi, p, x, n) for p in portals]
    weights = [dr.select(loc.h > 0, _rect_integral(mi, tab, k, loc), 0.0)
               for k, loc in enumerate(locs)]
    total = sum(weights[1:], weights[0])
    d, lo = mi.Vector3f(0.0, 0.0, 1.0), mi.Float(0.0)
    for k, (p, loc) in enumerate(zip(portals, locs)):
        share = weights[k] / dr.maximum(total, 1e-30)
        pick = mi.Point2f(dr.clip((u.x - lo) / dr.maximum(share, 1e-30), 0.0, 0.99999994), u.y)
        a, b = _sample_one(mi, tab, k, loc, pick, weights[k])
        eu, ev, out = _frame(p)
        q = dr.normalize(dr.tan(a) * _vec(mi, eu) + dr.tan(b) * _vec(mi, ev) + _vec(mi, out))
        d = dr.select((u.x >= lo) & (share > 0), q, d)
        lo = lo + share
    return d


def direction_pdf(mi, tab: PortalTables, portals, x, n, d):
    """Solid-angle density (Float, 1/sr) at which :func:`sample_direction` picks unit directions
    ``d`` from points ``x`` with normals ``n``: the sum over the portals ``d`` leaves the room
    through of the table's cell value / (the tables' total integral over what ``x`` sees * the
    Jacobian at ``d``); 0 for directions through no portal, below the horizon's clip
    (:class:`_Local`) and for points outside every portal's plane."""
    import drjit as dr

    cells = tab.cells
    num, total = mi.Float(0.0), mi.Float(0.0)
    for k, p in enumerate(portals):
        loc = _Local(mi, p, x, n)
        eu, ev, out = _frame(p)
        du, dv, dm = dr.dot(d, _vec(mi, eu)), dr.dot(d, _vec(mi, ev)), dr.dot(d, _vec(mi, out))
        inside = loc.h > 0
        total += dr.select(inside, _rect_integral(mi, tab, k, loc), 0.0)
        a, b = dr.atan2(du, dm), dr.atan2(dv, dm)
        through = inside & (dm > 0) & (a >= loc.a0) & (a <= loc.a1) & (b >= loc.b0) & (b <= loc.b1)
        i, j = _grid(mi, a, cells)[0], _grid(mi, b, cells)[0]
        f = dr.gather(mi.Float, tab.f, k * cells * cells + i * cells + j, through)
        num += dr.select(through, f / _jacobian(du, dv, dr.maximum(dm, 1e-12)), 0.0)
    return dr.select(total > 0, num / dr.maximum(total, 1e-30), 0.0)


def portal_sample(mi, mi_scene, emitter, si, bsdf, portals, u, active):
    """One portal sample of an environment emitter's reflected light at hits ``si``: (value, pdf,
    bsdf_pdf), ``value`` = BSDF * cosine * the emitter's radiance along the direction / pdf where the
    shadow ray reaches the environment (0 elsewhere, and for points outside every portal), ``pdf``
    its solid-angle density (:func:`direction_pdf`) and ``bsdf_pdf`` the BSDF's density of the same
    direction, for the caller's multiple importance sampling weight."""
    import drjit as dr

    tab = portal_tables(mi, emitter, portals)
    n = _viewer_normal(mi, si)
    d = sample_direction(mi, tab, portals, si.p, n, u)
    pdf = direction_pdf(mi, tab, portals, si.p, n, d)
    on = active & (pdf > 0)
    on &= ~mi_scene.ray_test(si.spawn_ray(d), on)
    sky = dr.zeros(mi.SurfaceInteraction3f, dr.width(d))
    sky.wi = -d
    sky.wavelengths = si.wavelengths
    radiance = emitter.eval(sky, on)
    f, pdf_b = bsdf.eval_pdf(mi.BSDFContext(), si, si.to_local(d), on)
    value = dr.select(on, f * radiance / dr.maximum(pdf, 1e-30), 0.0)
    return value, dr.select(on, pdf, 0.0), pdf_b


def light_pdf(mi, emitter, portals, si, d):
    """The portal strategy's solid-angle density of directions ``d`` at hits ``si`` (for the BSDF
    sample's multiple importance sampling weight)."""
    return direction_pdf(mi, portal_tables(mi, emitter, portals), portals, si.p, _viewer_normal(mi, si), d)


def _viewer_normal(mi, si):
    """The shading normal on the viewer's side of hits ``si`` (a two-sided BSDF seen from its back
    reflects on that side)."""
    import drjit as dr

    return si.sh_frame.n * dr.select(si.wi.z < 0, -1.0, 1.0)
