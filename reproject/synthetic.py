"""Procedural two-layer scenes with exact flows and ground truth at any time, for tests and benchmarks.

A textured background moves by an affine, linear-in-time motion about the screen centre c:
    x(tau) = x0 + tau * (M (x0 - c) + b),   tau in [0, 1] (t = 0, t + 1 = 1),
and an optional textured foreground rectangle (nearer) translates by v pixels per frame interval.
Frames are point-sampled at pixel centres (x, y) = (j + 0.5, i + 0.5). Depth: background
``bg_depth + bg_depth_slope * (x0 - c_x)`` (constant in time; may be +inf) and foreground
``fg_depth + tau * fg_dz``. Radiance is scaled by (1 + light_change * tau), so I_t and I_{t+1}
differ even for a static surface and one can tell which side a colour came from.
"""
from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np

from frames.exr import FrameBuffers


def _tex(u, v, freqs, base, amp):
    out = []
    for (fu, fv, ph) in freqs:
        out.append(base + amp * np.sin(2 * np.pi * (u / fu + ph)) * np.cos(2 * np.pi * (v / fv + 0.5 * ph)))
    return np.stack(out, axis=-1)


def bg_texture(x, y):
    """Smooth background radiance at material coordinates (x, y) (pixels at t), shape (..., 3)."""
    return _tex(x, y, ((13.0, 11.0, 0.1), (9.0, 17.0, 0.4), (21.0, 7.0, 0.7)), 0.45, 0.3)


def fg_texture(x, y):
    """Smooth foreground radiance at rectangle-local coordinates, shape (..., 3)."""
    return _tex(x, y, ((7.0, 5.0, 0.2), (6.0, 9.0, 0.5), (11.0, 4.0, 0.9)), 0.8, 0.15)


@dataclasses.dataclass(frozen=True)
class LayeredScene:
    height: int = 32
    width: int = 48
    bg_matrix: tuple = ((0.0, 0.0), (0.0, 0.0))  # M, per frame interval
    bg_shift: tuple = (0.0, 0.0)  # b, pixels per frame interval
    bg_depth: float = 10.0
    bg_depth_slope: float = 0.0  # world units per pixel of x, at t
    fg_box: Optional[tuple] = None  # (x0, y0, x1, y1) screen pixels at t, covers x0 <= x < x1
    fg_velocity: tuple = (0.0, 0.0)
    fg_depth: float = 5.0
    fg_dz: float = 0.0
    light_change: float = 0.0

    @property
    def center(self):
        return np.array([self.width / 2.0, self.height / 2.0])

    def _grid(self):
        y, x = np.meshgrid(np.arange(self.height) + 0.5, np.arange(self.width) + 0.5, indexing="ij")
        return np.stack([x, y], axis=-1)

    def _fg_mask(self, q, tau):
        if self.fg_box is None:
            return np.zeros(q.shape[:-1], bool)
        x0, y0, x1, y1 = self.fg_box
        vx, vy = self.fg_velocity
        x, y = q[..., 0] - tau * vx, q[..., 1] - tau * vy
        return (x >= x0) & (x < x1) & (y >= y0) & (y < y1)

    def bg_source(self, q, tau):
        """Material point x0 (position at t) of the background seen at screen position q at time tau."""
        m = np.asarray(self.bg_matrix, float)
        a = np.eye(2) + tau * m
        c = self.center
        rhs = q - c - tau * np.asarray(self.bg_shift, float)
        return c + np.linalg.solve(a, rhs.reshape(-1, 2).T).T.reshape(q.shape)

    def _bg_depth(self, x0):
        if not np.isfinite(self.bg_depth):
            return np.full(x0.shape[:-1], np.inf)
        return self.bg_depth + self.bg_depth_slope * (x0[..., 0] - self.center[0])

    def render(self, tau: float):
        """(rgb (H, W, 3), depth (H, W), fg mask (H, W)) at time tau, float32 / bool."""
        q = self._grid()
        fg = self._fg_mask(q, tau)
        x0 = self.bg_source(q, tau)
        rgb = bg_texture(x0[..., 0], x0[..., 1])
        z = self._bg_depth(x0)
        if self.fg_box is not None:
            loc = q - tau * np.asarray(self.fg_velocity, float) - np.asarray(self.fg_box[:2], float)
            rgb = np.where(fg[..., None], fg_texture(loc[..., 0], loc[..., 1]), rgb)
            z = np.where(fg, self.fg_depth + tau * self.fg_dz, z)
        rgb = rgb * (1.0 + self.light_change * tau)
        return rgb.astype(np.float32), z.astype(np.float32), fg

    def flow(self, tau: int):
        """Exact forward flow of frame 0 (tau=0) or backward flow of frame 1 (tau=1), (H, W, 3)."""
        q = self._grid()
        m = np.asarray(self.bg_matrix, float)
        b = np.asarray(self.bg_shift, float)
        c = self.center
        if tau == 0:
            v = (q - c) @ m.T + b
        else:
            v = self.bg_source(q, 1.0) - q
        vz = np.zeros(q.shape[:-1])
        fg = self._fg_mask(q, float(tau))
        sign = 1.0 if tau == 0 else -1.0
        v = np.where(fg[..., None], sign * np.asarray(self.fg_velocity, float), v)
        vz = np.where(fg, sign * self.fg_dz, vz)
        return np.concatenate([v, vz[..., None]], axis=-1).astype(np.float32)

    def frames(self):
        """(prev, next) FrameBuffers: frame t with fwd, frame t + 1 with bwd."""
        rgb0, z0, _ = self.render(0.0)
        rgb1, z1, _ = self.render(1.0)
        return FrameBuffers(rgb0, z0, self.flow(0), None), FrameBuffers(rgb1, z1, None, self.flow(1))

    def ground_truth(self, n: int):
        """Ground-truth rgb at alpha = k / n, k = 1..n-1."""
        return [self.render(k / n)[0] for k in range(1, n)]


def demo_scene(height: int = 64, width: int = 96) -> LayeredScene:
    """Zooming, rotating, panning background (finite depth with a slope) and a foreground box moving diagonally."""
    th, zoom = 0.03, 0.04
    m = ((zoom * np.cos(th) + np.cos(th) - 1.0, -np.sin(th) * (1 + zoom)),
         (np.sin(th) * (1 + zoom), zoom * np.cos(th) + np.cos(th) - 1.0))
    return LayeredScene(
        height=height, width=width, bg_matrix=m, bg_shift=(2.0, -1.0), bg_depth=10.0, bg_depth_slope=0.02,
        fg_box=(0.3 * width, 0.3 * height, 0.55 * width, 0.65 * height), fg_velocity=(0.12 * width, 0.08 * height),
        fg_depth=5.0, fg_dz=-0.5, light_change=0.1,
    )
