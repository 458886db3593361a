"""Independent numpy references (scalar Python loops) for the reproject tests, and checks of the references.

Written from docs/design.md / the seed slides, not from reproject/: pixel (i, j) has centre
(x, y) = (j + 0.5, i + 0.5); bilinear between texel centres with clamp-to-edge.
"""
from __future__ import annotations

import math

import numpy as np


def bilinear_ref(buf: np.ndarray, x: float, y: float) -> np.ndarray:
    """Scalar bilinear lookup, clamp-to-edge. buf (H, W, C)."""
    h, w = buf.shape[:2]
    u = min(max(x - 0.5, 0.0), w - 1.0)
    v = min(max(y - 0.5, 0.0), h - 1.0)
    j0, i0 = int(math.floor(u)), int(math.floor(v))
    j1, i1 = min(j0 + 1, w - 1), min(i0 + 1, h - 1)
    fu, fv = u - j0, v - i0
    b = buf.astype(np.float64)
    return ((1 - fu) * (1 - fv) * b[i0, j0] + fu * (1 - fv) * b[i0, j1]
            + (1 - fu) * fv * b[i1, j0] + fu * fv * b[i1, j1])


def nearest_ref(buf: np.ndarray, x: float, y: float):
    h, w = buf.shape[:2]
    j = min(max(int(math.floor(min(max(x, -1.0), w + 1.0))), 0), w - 1)
    i = min(max(int(math.floor(min(max(y, -1.0), h + 1.0))), 0), h - 1)
    return buf[i, j]


def on_screen(x, y, h, w) -> bool:
    return 0 <= x < w and 0 <= y < h


def search_ref(flow, depth, s, seed, iterations):
    """Per-pixel fixed-point search from seed (H, W, 2); returns pos, residual (inf off screen), depth."""
    h, w = depth.shape
    pos = np.zeros((h, w, 2))
    res = np.zeros((h, w))
    z = np.zeros((h, w))
    for i in range(h):
        for j in range(w):
            p = np.array([j + 0.5, i + 0.5])
            q = np.asarray(seed[i, j], np.float64)
            for _ in range(iterations):
                q = p - s * bilinear_ref(flow[..., :2], q[0], q[1])
            d = q + s * bilinear_ref(flow[..., :2], q[0], q[1]) - p
            pos[i, j] = q
            res[i, j] = math.hypot(d[0], d[1]) if on_screen(q[0], q[1], h, w) else math.inf
            z[i, j] = float(nearest_ref(depth, q[0], q[1])) + s * float(nearest_ref(flow[..., 2], q[0], q[1]))
    return pos, res, z


def reproject_ref(rgb0, z0, vf, rgb1, z1, vb, alpha, eps1=0.5, eps2=0.05, iterations=3, dual=True):
    """The whole B-frame (plain [+ dual] seeds: nearest converged, else lowest residual; residual fallback) per pixel."""
    h, w = z0.shape
    grid = np.stack(np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5, indexing="xy"), -1)
    out = np.zeros((h, w, 3))
    fail = np.zeros((h, w), bool)

    def best(flow, depth, s, other):
        cands = [search_ref(flow, depth, s, grid, iterations)]
        if dual:
            seed = np.array([[grid[i, j] + s * bilinear_ref(other[..., :2], *grid[i, j]) for j in range(w)] for i in range(h)])
            cands.append(search_ref(flow, depth, s, seed, iterations))
        pos, res, z = (np.zeros((h, w, 2)), np.zeros((h, w)), np.zeros((h, w)))
        for i in range(h):
            for j in range(w):
                conv = [c for c in cands if c[1][i, j] < eps1]
                if conv:  # nearest converged surface (within eps2), then lowest residual
                    zmin = min(c[2][i, j] for c in conv)
                    tol = eps2 * abs(zmin) if math.isfinite(zmin) else 0.0
                    pool = [c for c in conv if c[2][i, j] <= zmin + tol]
                else:
                    pool = cands
                c = min(pool, key=lambda c: c[1][i, j])  # first on ties
                pos[i, j], res[i, j], z[i, j] = c[0][i, j], c[1][i, j], c[2][i, j]
        return pos, res, z

    pf, ef, zf = best(vf, z0, alpha, vb)
    pb, eb, zb = best(vb, z1, 1 - alpha, vf)
    for i in range(h):
        for j in range(w):
            cf, cb = ef[i, j] < eps1, eb[i, j] < eps1
            a, b = zf[i, j], zb[i, j]
            agree = (a == b) or (math.isfinite(a) and math.isfinite(b) and abs(a - b) < eps2 * max(abs(a), abs(b)))
            fbetter = ef[i, j] < eb[i, j] or (ef[i, j] == eb[i, j] and alpha <= 0.5)
            c0f = bilinear_ref(rgb0, *pf[i, j])
            c1b = bilinear_ref(rgb1, *pb[i, j])
            if cf and cb and agree:
                if fbetter:
                    q = pf[i, j] + bilinear_ref(vf[..., :2], *pf[i, j])
                    out[i, j] = (1 - alpha) * c0f + alpha * bilinear_ref(rgb1, *q)
                else:
                    q = pb[i, j] + bilinear_ref(vb[..., :2], *pb[i, j])
                    out[i, j] = (1 - alpha) * bilinear_ref(rgb0, *q) + alpha * c1b
            elif cf and cb:
                out[i, j] = c0f if a <= b else c1b
            elif cf:
                out[i, j] = c0f
            elif cb:
                out[i, j] = c1b
            else:
                fail[i, j] = True
                out[i, j] = c0f if fbetter else c1b
    return out, fail


def test_bilinear_ref_reproduces_linear_ramp():
    h, w = 5, 7
    y, x = np.meshgrid(np.arange(h) + 0.5, np.arange(w) + 0.5, indexing="ij")
    img = np.stack([0.3 * x + 0.1 * y, -0.2 * x + 0.5 * y + 1, x * 0 + 2], -1)
    for (px, py) in [(1.3, 2.7), (0.5, 0.5), (6.2, 4.4), (3.0, 1.0)]:
        np.testing.assert_allclose(bilinear_ref(img, px, py), [0.3 * px + 0.1 * py, -0.2 * px + 0.5 * py + 1, 2], atol=1e-12)


def test_bilinear_ref_clamps_to_edge():
    img = np.arange(12, dtype=float).reshape(3, 4, 1)
    assert bilinear_ref(img, -5.0, -5.0)[0] == 0
    assert bilinear_ref(img, 100.0, 100.0)[0] == 11
    assert bilinear_ref(img, 0.5, 100.0)[0] == 8
