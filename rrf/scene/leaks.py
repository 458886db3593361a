"""Leak count of a room shell: pixel-centre rays that pass between two walls.

A built-in room is the box ``ROOM_BOX`` closed on every side but its open face (the Cornell box is
open at the front by design). A primary ray that is inside the room (its camera is inside, or it
enters through the open face) must hit a surface inside the room; one that misses, or hits a point
outside the room (farther than ``tol`` times the box's half side from the box, e.g. a wall overhang or the far side of a
neighbouring wall), slipped through a seam: the path tracer renders it black. Rays that never enter
the room (they pass beside the open box) are not counted. Tolerances are fractions of the box's half
side (half its largest side: 1 for ``ROOM_BOX``, so they read as world units there).
"""
from __future__ import annotations

import numpy as np

from rrf.scene.backend import is_vectorized, mitsuba_module
from rrf.scene.camera import Camera, make_camera, primary_rays
from rrf.scene.gbuffer import ray_arrays, vector_rows
from rrf.scene.load import LoadedScene

ROOM_BOX = np.array([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
OPEN_FACE = (2, +1)  # axis z, the +z side: the built-in rooms are open toward their cameras


def rays_inside_room(origins: np.ndarray, dirs: np.ndarray, box=ROOM_BOX, open_face=OPEN_FACE,
                     margin: float = 1e-4) -> np.ndarray:
    """(N,) bool: the ray starts inside ``box`` or enters it through the open face (its crossing
    of that face lies at least ``margin`` times the box's half side inside the face's edges)."""
    box = np.asarray(box, np.float64)
    margin = margin * half_side(box)
    axis, side = open_face
    plane = box[1 if side > 0 else 0, axis]
    start_in = np.all((origins > box[0]) & (origins < box[1]), axis=1)
    toward = (plane - origins[:, axis]) * dirs[:, axis]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (plane - origins[:, axis]) / dirs[:, axis]
    p = origins + t[:, None] * dirs
    others = [a for a in range(3) if a != axis]
    within = np.all([(p[:, a] > box[0, a] + margin) & (p[:, a] < box[1, a] - margin) for a in others], axis=0)
    enters = (toward > 0) & np.isfinite(t) & (t > 0) & within
    return start_in | enters


def half_side(box) -> float:
    """Half the largest side of a box (2, 3): the length the tolerances here are fractions of."""
    box = np.asarray(box, np.float64)
    return 0.5 * float(np.max(box[1] - box[0]))


def _mi_scene(scene):
    return getattr(scene, "mi_scene", scene)


def leak_mask(scene, cam: Camera, box=ROOM_BOX, open_face=OPEN_FACE, tol: float = 1e-3):
    """(inside, leak) boolean (H, W) masks of one camera's pixel-centre primary rays.

    ``scene``: a LoadedScene or a bare Mitsuba scene (a room built without its seams closed)."""
    mi = mitsuba_module()
    o, d = primary_rays(cam)
    if is_vectorized():
        si = _mi_scene(scene).ray_intersect(mi.Ray3f(*ray_arrays(o, d)))
        hit = np.array(si.is_valid(), bool)
        pos = vector_rows(si.p)
    else:  # scalar variants: one ray at a time
        sis = [_mi_scene(scene).ray_intersect(mi.Ray3f(mi.Point3f(*a), mi.Vector3f(*b))) for a, b in zip(o, d)]
        hit = np.array([bool(si.is_valid()) for si in sis])
        pos = np.array([np.array(si.p, np.float64).ravel() for si in sis]).reshape(-1, 3)
    box = np.asarray(box, np.float64)
    inside = rays_inside_room(o, d, box, open_face)
    tol = tol * half_side(box)
    outside = np.any((pos < box[0] - tol) | (pos > box[1] + tol), axis=-1)
    leak = inside & (~hit | outside)
    shape = (cam.height, cam.width)
    return inside.reshape(shape), leak.reshape(shape)


def random_cameras(scene: LoadedScene, count: int, width: int, height: int, seed: int,
                   fov_range=(0.7, 1.3)) -> list[Camera]:
    """``count`` cameras with origins uniform in the scene's camera box, targets uniform in its
    target box and horizontal fov uniform in ``fov_range`` times the scene's default fov."""
    rng = np.random.default_rng(seed)
    cb, tb = np.asarray(scene.camera_box), np.asarray(scene.target_box)
    d = scene.defaults
    cams = []
    for _ in range(count):
        o = rng.uniform(cb[0], cb[1])
        t = rng.uniform(tb[0], tb[1])
        fov = d.camera_fov * rng.uniform(*fov_range)
        cams.append(make_camera(o, t, d.camera_up, fov, width, height))
    return cams


def seam_points(rng: np.random.Generator, n: int, box=ROOM_BOX, open_face=OPEN_FACE,
                corner_fraction: float = 0.2) -> np.ndarray:
    """(n, 3) points where walls meet: uniform on the box's edges that do not lie in its open face,
    or (``corner_fraction`` of them) its corners where three walls meet."""
    box = np.asarray(box, np.float64)
    axis, side = open_face
    open_plane = box[1 if side > 0 else 0, axis]
    corners = np.array([[box[i, 0], box[j, 1], box[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    closed = corners[corners[:, axis] != open_plane]
    edges = [(a, b) for ia, a in enumerate(corners) for b in corners[ia + 1:]
             if np.sum(a != b) == 1 and not (a[axis] == open_plane and b[axis] == open_plane)]
    out = np.empty((n, 3))
    for k in range(n):
        if rng.random() < corner_fraction:
            out[k] = closed[rng.integers(len(closed))]
        else:
            a, b = edges[rng.integers(len(edges))]
            out[k] = a + rng.random() * (b - a)
    return out


def seam_cameras(scene: LoadedScene, count: int, size: int, seed: int, fov_range=(0.7, 1.3)) -> list[Camera]:
    """Cameras in the scene's camera box aimed at seam points, ``size`` x ``size`` pixels with
    ``size`` odd: the centre pixel's ray goes exactly through the seam point, and with a vertical up
    vector the whole centre column lies on a vertical seam (the rays most likely to slip through)."""
    if size % 2 != 1:
        raise ValueError(f"seam cameras need an odd image size, got {size}")
    rng = np.random.default_rng(seed)
    cb = np.asarray(scene.camera_box)
    d = scene.defaults
    targets = seam_points(rng, count)
    return [make_camera(rng.uniform(cb[0], cb[1]), t, d.camera_up, d.camera_fov * rng.uniform(*fov_range), size, size)
            for t in targets]


def count_leaks(scene, cams, box=ROOM_BOX, open_face=OPEN_FACE, tol: float = 1e-3) -> dict:
    """Leaking pixels over cameras: total, per camera, and the number of in-room pixels checked."""
    per = []
    inside_total = 0
    for cam in cams:
        inside, leak = leak_mask(scene, cam, box, open_face, tol)
        per.append(int(leak.sum()))
        inside_total += int(inside.sum())
    return {"leaks": int(sum(per)), "per_camera": per, "cameras_leaking": int(sum(p > 0 for p in per)),
            "inside_pixels": inside_total}
