"""Motion flow between two frames (docs/design.md frame contract), from G-buffer positions.

Forward flow of frame t: for each pixel, the surface point p seen at its centre is carried to time
t+1 by its object's rigid motion, ``p' = M_{t+1}[id] M_t[id]^-1 p``, and projected with camera t+1:
``flow.xy = screen_{t+1}(p') - (j + 0.5, i + 0.5)`` (pixels, x right, y down), ``flow.z =
depth_{t+1}(p') - depth_t(p)`` (world units). Background pixels carry the ray direction at infinity:
``flow.xy`` is the screen motion of that direction (camera rotation only) and ``flow.z = 0``. The
backward flow of frame t+1 is the same construction from t+1 to t. Points that end behind the next
camera get a finite displacement far off screen.
"""
from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from rrf.scene.camera import Camera, basis, tan_half_fov, view_to_screen
from rrf.scene.gbuffer import GBuffer

OFFSCREEN = 1.0e4  # px: displacement used when the carried point is behind the other camera


def motion_flow(g: GBuffer, cam_from: Camera, cam_to: Camera, poses_from: np.ndarray, poses_to: np.ndarray) -> np.ndarray:
    """(H, W, 3) float32 flow from the frame of ``g`` (camera ``cam_from``, object poses
    ``poses_from`` (K, 4, 4)) to the frame with ``cam_to`` and ``poses_to``. The objects' relative
    motions and the camera frame are formed on the host in float64; the per-pixel work is one jitted
    float32 program (:func:`_flow_kernel`; compiled once per frame size and object count)."""
    H, W = g.depth.shape
    rel = np.einsum("kij,kjl->kil", np.asarray(poses_to, np.float64).reshape(-1, 4, 4),
                    np.linalg.inv(np.asarray(poses_from, np.float64).reshape(-1, 4, 4)))
    if len(rel) == 0:  # no objects: every pixel is background (the kernel still gathers a row)
        rel = np.eye(4)[None]
    r, u, f = basis(cam_to)
    tx, ty = tan_half_fov(cam_to)
    out = _flow_kernel(g.position.reshape(-1, 3), g.object_id.reshape(-1), g.depth.reshape(-1), g.ray_dir.reshape(-1, 3),
                       np.asarray(rel[:, :3, :3], np.float32), np.asarray(rel[:, :3, 3], np.float32),
                       np.stack([r, u, f]).astype(np.float32), np.asarray(cam_to.origin, np.float32),
                       np.asarray([tx, ty], np.float32), width=W, height=H)
    return np.asarray(out).reshape(H, W, 3)


@partial(jax.jit, static_argnames=("width", "height"))
def _flow_kernel(pos, object_id, depth, ray_dir, rot, trans, frame, origin, tan_xy, width: int, height: int):
    """Per pixel (N = H * W rows, float32): carry a hit's point by its object's motion (rot, trans
    (K, 3, 3), (K, 3)) and project it with the camera ``frame`` (rows right, up, forward; ``origin``,
    ``tan_xy`` the tangents of the half fields of view); a background pixel's ray direction is
    projected at infinity. Returns (N, 3): screen displacement x, y (px) and depth change."""
    hit = object_id >= 0
    k = jnp.maximum(object_id, 0)
    m = jnp.concatenate([rot.reshape(-1, 9), trans], axis=1)[k]  # (N, 12): one row gather per pixel
    p = [pos[:, j] for j in range(3)]
    moved = [m[:, 3 * i] * p[0] + m[:, 3 * i + 1] * p[1] + m[:, 3 * i + 2] * p[2] + m[:, 9 + i] for i in range(3)]

    def screen(v):  # v: 3 columns (world offsets or directions) -> screen (N, 2) px and the forward distance
        c = [frame[i, 0] * v[0] + frame[i, 1] * v[1] + frame[i, 2] * v[2] for i in range(3)]  # elementwise: no tiny dots
        x, y = view_to_screen(c[0], c[1], c[2], tan_xy[0], tan_xy[1], width, height)
        return jnp.stack([x, y], axis=1), c[2]

    surf, zs = screen([moved[i] - origin[i] for i in range(3)])
    bg, zb = screen([ray_dir[:, i] for i in range(3)])
    n = jnp.arange(pos.shape[0], dtype=jnp.int32)
    centre = jnp.stack([n % width, n // width], axis=1).astype(jnp.float32) + 0.5
    xy = jnp.where(hit[:, None], surf, bg) - centre
    bad = jnp.where(hit, zs <= 1e-9, zb <= 1e-9)  # behind the other camera
    xy = jnp.where(bad[:, None], jnp.sign(xy + 1e-30) * OFFSCREEN, jnp.clip(xy, -OFFSCREEN, OFFSCREEN))
    z = jnp.where(hit & ~bad, zs - depth, 0.0)
    return jnp.concatenate([xy, z[:, None]], axis=1)
