"""Pixel masks of the reprojection benchmark's diagnostics: geometric edges and the screen border."""
from __future__ import annotations

import numpy as np


def edge_mask(g) -> "np.ndarray":
    """Pixels next to a geometric discontinuity of G-buffer ``g`` (3x3 neighbourhood): another object,
    a depth jump (> 2% relative, or surface against background) or a crease (normals > ~25 deg apart).
    On a frame with one sample at each pixel centre these edges are aliased steps whose sub-pixel
    position no image-based method can recover exactly."""
    H, W = g.depth.shape
    oid = np.pad(g.object_id, 1, mode="edge")
    z = np.pad(np.where(np.isfinite(g.depth), g.depth, np.inf), 1, mode="edge")
    nrm = np.pad(g.normal, ((1, 1), (1, 1), (0, 0)), mode="edge")
    c_oid, c_z, c_n = oid[1:-1, 1:-1], z[1:-1, 1:-1], nrm[1:-1, 1:-1]
    m = np.zeros((H, W), bool)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di == dj == 0:
                continue
            sl = (slice(1 + di, 1 + di + H), slice(1 + dj, 1 + dj + W))
            zo = z[sl]
            fin = np.isfinite(zo) & np.isfinite(c_z)
            jump = np.where(fin, np.abs(zo - np.where(fin, c_z, 0)) > 0.02 * np.minimum(np.where(fin, zo, 1), np.where(fin, c_z, 1)),
                            np.isfinite(zo) != np.isfinite(c_z))
            crease = (nrm[sl] * c_n).sum(-1) < 0.9
            m |= (oid[sl] != c_oid) | jump | (crease & fin)
    return m


def border_mask(height: int, width: int, band: int) -> "np.ndarray":
    """Pixels within ``band`` px of the screen border (where content enters or leaves the screen)."""
    m = np.ones((height, width), bool)
    b = int(max(0, band))
    if 2 * b < height and 2 * b < width:
        m[b:height - b, b:width - b] = False
    return m
