"""Pinhole cameras: ray generation at exact pixel centres and world-to-screen projection in JAX.

Conventions (docs/design.md): pixel (row i, column j) has its centre at screen (x, y) = (j + 0.5, i + 0.5),
x to the right, y down, in pixels. ``fov`` is the horizontal field of view in degrees. View depth is
the distance along the camera's forward axis (not along the ray). The frame matches Mitsuba's
``perspective`` sensor with ``fov_axis='x'`` and ``to_world = look_at(origin, target, up)``.
"""
from __future__ import annotations

import functools
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from .row_products import one_blas_thread


class Camera(NamedTuple):
    """A pinhole camera; a pytree of arrays so it can be passed to jitted code."""

    origin: np.ndarray  # (3,) world
    target: np.ndarray  # (3,) world
    up: np.ndarray  # (3,) world, need not be orthogonal to the view axis
    fov: float  # horizontal, degrees
    width: int
    height: int


def make_camera(origin, target, up=(0.0, 1.0, 0.0), fov=40.0, width=64, height=64) -> Camera:
    """Build a validated Camera; raises ValueError with a one-line reason on degenerate input."""
    o = np.asarray(origin, np.float64).reshape(3)
    t = np.asarray(target, np.float64).reshape(3)
    u = np.asarray(up, np.float64).reshape(3)
    if not (np.isfinite(o).all() and np.isfinite(t).all() and np.isfinite(u).all()):
        raise ValueError("camera origin, target and up must be finite")
    if np.linalg.norm(t - o) < 1e-9:
        raise ValueError("camera target equals its origin")
    f = (t - o) / np.linalg.norm(t - o)
    if np.linalg.norm(np.cross(u, f)) < 1e-6 * max(np.linalg.norm(u), 1e-30):
        raise ValueError("camera up is parallel to the view direction")
    if not (0.0 < float(fov) < 180.0):
        raise ValueError(f"camera fov must be in (0, 180) degrees, got {fov}")
    if int(width) < 1 or int(height) < 1:
        raise ValueError(f"camera size must be at least 1x1, got {width}x{height}")
    return Camera(o, t, u, float(fov), int(width), int(height))


def basis(cam: Camera, xp=np):
    """(right, true_up, forward) unit vectors in world space."""
    o, t, u = (xp.asarray(a, dtype=xp.float64 if xp is np else None) for a in (cam.origin, cam.target, cam.up))
    f = t - o
    f = f / xp.linalg.norm(f)
    left = xp.cross(u, f)
    left = left / xp.linalg.norm(left)
    true_up = xp.cross(f, left)
    return -left, true_up, f


def tan_half_fov(cam: Camera) -> tuple[float, float]:
    """(tan of half the horizontal fov, tan of half the vertical fov)."""
    tx = float(np.tan(np.radians(cam.fov) / 2.0))
    return tx, tx * cam.height / cam.width


def pixel_centres(width: int, height: int) -> np.ndarray:
    """(H, W, 2) screen positions (x, y) of pixel centres (float64; one read-only array per size,
    made once: every full-frame render asks for it)."""
    return _pixel_centres(int(width), int(height))


@functools.lru_cache(maxsize=16)
def _pixel_centres(width: int, height: int) -> np.ndarray:
    ys, xs = np.meshgrid(np.arange(height) + 0.5, np.arange(width) + 0.5, indexing="ij")
    c = np.stack([xs, ys], axis=-1)
    c.flags.writeable = False
    return c


def screen_directions(cam: Camera, screen_xy: np.ndarray) -> np.ndarray:
    """Unit world directions (..., 3) of rays through screen positions (..., 2) in pixels (float64)."""
    r, u, f = basis(cam)
    tx, ty = tan_half_fov(cam)
    sx = (2.0 * screen_xy[..., 0] / cam.width - 1.0) * tx
    sy = (1.0 - 2.0 * screen_xy[..., 1] / cam.height) * ty
    # per component on (...,) arrays: the same operations in the same order as on broadcast (..., 3)
    # arrays (bit for bit), a third of the time
    c = [sx * r[k] + sy * u[k] + f[k] for k in range(3)]
    norm = np.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
    return np.stack([x / norm for x in c], axis=-1)


def pixel_centres_at(width: int, pixels: np.ndarray) -> np.ndarray:
    """(N, 2) screen positions (x, y) of the centres of pixels given by flat row-major indices."""
    p = np.asarray(pixels, np.int64)
    return np.stack([p % width + 0.5, p // width + 0.5], axis=-1).astype(np.float64)


def check_pixels(cam: Camera, pixels) -> np.ndarray:
    """Flat row-major pixel indices as sorted unique int64 in [0, H*W); ValueError (one line) otherwise."""
    p = np.asarray(pixels)
    if p.ndim != 1 or (p.size and not np.issubdtype(p.dtype, np.integer)):
        raise ValueError(f"pixels must be a 1-D array of flat pixel indices, got shape {p.shape} dtype {p.dtype}")
    p = p.astype(np.int64)
    if p.size and (p.min() < 0 or p.max() >= cam.width * cam.height):
        raise ValueError(f"pixel indices must lie in [0, {cam.width * cam.height}), got [{p.min()}, {p.max()}]")
    if p.size > 1 and np.any(np.diff(p) <= 0):
        p = np.unique(p)
    return p


def primary_rays(cam: Camera, pixels: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Origins (N, 3) and unit directions (N, 3) through pixel centres, row-major: every pixel
    (N = H*W) or the given flat indices (``check_pixels``)."""
    if pixels is None:
        xy = pixel_centres(cam.width, cam.height)
    else:
        xy = pixel_centres_at(cam.width, check_pixels(cam, pixels))
    d = screen_directions(cam, xy).reshape(-1, 3)
    o = np.broadcast_to(cam.origin, d.shape).copy()
    return o, d


def view_to_screen(right, up, forward, tx: float, ty: float, width: int, height: int, xp=jnp):
    """Screen (x, y) in pixels from view-space coordinates (components along the camera's right, up
    and forward axes; ``tx``, ``ty`` the tangents of the half fields of view): the one definition of
    the screen convention (x right, y down, pixel centres at +0.5). A forward component ~0 is clamped."""
    safe = xp.where(xp.abs(forward) > 1e-12, forward, 1e-12)
    x = (1.0 + right / (safe * tx)) * (0.5 * width)
    y = (1.0 - up / (safe * ty)) * (0.5 * height)
    return x, y


def project(cam: Camera, points, xp=jnp):
    """World points (..., 3) to (screen x, screen y, view depth). Works with jnp (jittable) or np.

    Points behind the camera get depth <= 0 and a screen position that callers must mask.
    """
    r, u, f = (xp.asarray(v) for v in basis(cam))
    tx, ty = tan_half_fov(cam)
    d = points - xp.asarray(cam.origin)
    x, y, z = _view_components(d, r, u, f, xp)
    x, y = view_to_screen(x, y, z, tx, ty, cam.width, cam.height, xp)
    return xp.stack([x, y, z], axis=-1)


def project_direction(cam: Camera, dirs, xp=jnp):
    """Directions at infinity (..., 3) to screen (x, y); the third output is the forward cosine."""
    r, u, f = (xp.asarray(v) for v in basis(cam))
    tx, ty = tan_half_fov(cam)
    x, y, z = _view_components(dirs, r, u, f, xp)
    x, y = view_to_screen(x, y, z, tx, ty, cam.width, cam.height, xp)
    return xp.stack([x, y, z], axis=-1)


def _view_components(d, r, u, f, xp):
    """(d . r, d . u, d . f) of vectors d (..., 3): numpy with the BLAS on one thread
    (``row_products``), jnp as it is."""
    if xp is not np:
        return d @ r, d @ u, d @ f
    with one_blas_thread():
        return d @ r, d @ u, d @ f


def mitsuba_sensor_dict(cam: Camera, spp: int = 1, rfilter: str = "box") -> dict:
    """The equivalent Mitsuba perspective sensor description (for mi.render and cross-checks)."""
    from rrf.scene.backend import mitsuba_module

    mi = mitsuba_module()
    return {
        "type": "perspective",
        "fov_axis": "x",
        "fov": cam.fov,
        "near_clip": 1e-3,
        "far_clip": 1e5,
        "to_world": mi.ScalarTransform4f().look_at(
            origin=[float(v) for v in cam.origin], target=[float(v) for v in cam.target], up=[float(v) for v in cam.up]
        ),
        "sampler": {"type": "independent", "sample_count": int(spp)},
        "film": {
            "type": "hdrfilm",
            "width": cam.width,
            "height": cam.height,
            "rfilter": {"type": rfilter},
            "pixel_format": "rgb",
            "component_format": "float32",
        },
    }
