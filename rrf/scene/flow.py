"""Motion flow between two frames (DESIGN.md frame contract), from G-buffer positions.

Forward flow of frame t: for each pixel, the surface point p seen at its centre is carried to time
t+1 by its object's rigid motion, ``p' = M_{t+1}[id] M_t[id]^-1 p``, and projected with camera t+1:
``flow.xy = screen_{t+1}(p') - (j + 0.5, i + 0.5)`` (pixels, x right, y down), ``flow.z =
depth_{t+1}(p') - depth_t(p)`` (world units). Background pixels carry the ray direction at infinity:
``flow.xy`` is the screen motion of that direction (camera rotation only) and ``flow.z = 0``. The
backward flow of frame t+1 is the same construction from t+1 to t. Points that end behind the next
camera get a finite displacement far off screen.
"""
from __future__ import annotations

import numpy as np

from rrf.scene.camera import Camera, pixel_centres, project, project_direction
from rrf.scene.gbuffer import GBuffer

OFFSCREEN = 1.0e4  # px: displacement used when the carried point is behind the other camera


def motion_flow(g: GBuffer, cam_from: Camera, cam_to: Camera, poses_from: np.ndarray, poses_to: np.ndarray) -> np.ndarray:
    """(H, W, 3) float32 flow from the frame of ``g`` (camera ``cam_from``, object poses
    ``poses_from`` (K, 4, 4)) to the frame with ``cam_to`` and ``poses_to``."""
    H, W = g.depth.shape
    h = g.object_id.reshape(-1) >= 0
    pos = g.position.reshape(-1, 3).astype(np.float64)
    oid = g.object_id.reshape(-1)
    rel = np.einsum("kij,kjl->kil", np.asarray(poses_to, np.float64), np.linalg.inv(np.asarray(poses_from, np.float64)))
    moved = pos  # objects at rest keep their points: only the moved objects' pixels are transformed
    for k in np.flatnonzero(~np.all(np.isclose(rel, np.eye(4), rtol=0.0, atol=0.0), axis=(1, 2))):
        sel = oid == k
        if sel.any():
            moved = moved.copy() if moved is pos else moved
            moved[sel] = pos[sel] @ rel[k, :3, :3].T + rel[k, :3, 3]
    proj = np.asarray(project(cam_to, moved, np))
    centre = pixel_centres(W, H).reshape(-1, 2)
    pd = np.asarray(project_direction(cam_to, g.ray_dir.reshape(-1, 3).astype(np.float64), np))
    xy = np.where(h[:, None], proj[:, :2], pd[:, :2]) - centre  # surface points, or directions at infinity
    bad = np.where(h, proj[:, 2] <= 1e-9, pd[:, 2] <= 1e-9)  # behind the other camera
    xy = np.where(bad[:, None], np.sign(xy + 1e-30) * OFFSCREEN, np.clip(xy, -OFFSCREEN, OFFSCREEN))
    z = np.where(h & ~bad, proj[:, 2] - g.depth.reshape(-1).astype(np.float64), 0.0)
    return np.concatenate([xy, z[:, None]], axis=1).reshape(H, W, 3).astype(np.float32)
