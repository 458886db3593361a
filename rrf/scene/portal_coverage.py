"""Whether a scene's portals cover every opening its environment light comes through.

Through declared portals the environment's direct light at a diffuse hit is the portals' light sample
alone (rrf.scene.lights): a direction that reaches the sky outside every portal is never sampled
there, so an undeclared opening would leave its light out of the frame without a trace. This check
refuses such a declaration. Rays start at points of the camera box that lie inside the room (most of
their directions hit geometry) and at the surfaces those rays hit (one bounce, so an opening the
camera box does not see is still found); every ray that reaches the sky must cross a portal (each
grown by ``EDGE_MARGIN`` of its sides, so rays grazing its rim count as through it).
"""
from __future__ import annotations

import numpy as np

from rrf.scene.validation import SceneError

ORIGINS = 16  # camera-box points
DIRECTIONS = 1024  # uniform directions per camera-box point
BOUNCE_RAYS = 16384  # rays from the first hits (one direction each, on the side the first ray came from)
EDGE_MARGIN = 0.02  # a crossing this share of a portal's side outside it still counts as through it
UNCOVERED_SHARE = 0.01  # more than this share of the rays reaching the sky outside every portal is refused
UNCOVERED_RAYS = 3  # ... and more than this many (a ray grazing a portal's rim is not an opening)
INSIDE_SHARE = 0.5  # a camera-box point counts as inside the room when under this share of its rays escape


def _sphere(rng: np.random.Generator, n: int) -> np.ndarray:
    z = rng.uniform(-1.0, 1.0, n)
    phi = rng.uniform(0.0, 2.0 * np.pi, n)
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _trace(mi, mi_scene, origins: np.ndarray, dirs: np.ndarray):
    """(hit (N,) bool, points (N, 3), normals (N, 3)) of the rays' first hits (float64 arrays)."""
    def vector(a, kind):
        return kind(*(mi.Float(np.ascontiguousarray(a[:, c], np.float32)) for c in range(3)))

    def rows(v):
        return np.stack([np.array(v.x, np.float64), np.array(v.y, np.float64), np.array(v.z, np.float64)], axis=1)

    si = mi_scene.ray_intersect(mi.Ray3f(vector(origins, mi.Point3f), vector(dirs, mi.Vector3f)))
    return np.array(si.is_valid(), bool), rows(si.p), rows(si.n)


def through_portals(origins: np.ndarray, dirs: np.ndarray, portals, margin: float = EDGE_MARGIN) -> np.ndarray:
    """(N,) bool: whether each ray (origin, direction; world units) crosses one of ``portals``
    (rrf.scene.portals.Portal each) ahead of its origin, each grown by ``margin`` of its sides."""
    out = np.zeros(len(origins), bool)
    for p in portals:
        denom = dirs @ p.normal
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((p.corner - origins) @ p.normal) / denom
        point = origins + np.nan_to_num(t)[:, None] * dirs - p.corner
        a = point @ p.edge_u / (p.edge_u @ p.edge_u)
        b = point @ p.edge_v / (p.edge_v @ p.edge_v)
        inside = (np.abs(a - 0.5) <= 0.5 + margin) & (np.abs(b - 0.5) <= 0.5 + margin)
        out |= (np.abs(denom) > 1e-12) & (t > 0) & inside
    return out


def check_coverage(mi, mi_scene, portals, camera_box, unit: float, source: str, seed: int = 0) -> dict:
    """The counts of the check (rays traced, reaching the sky, outside every portal); SceneError (one
    line, with a point on the first uncovered ray) when more than ``UNCOVERED_SHARE`` of the rays
    that reach the sky (and more than ``UNCOVERED_RAYS``) pass outside every portal."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(camera_box, np.float64)
    starts = lo + rng.random((ORIGINS, 3)) * (hi - lo)
    origins = np.repeat(starts, DIRECTIONS, axis=0)
    dirs = np.tile(_sphere(rng, DIRECTIONS), (ORIGINS, 1))
    hit, points, normals = _trace(mi, mi_scene, origins, dirs)
    inside = np.repeat((~hit).reshape(ORIGINS, DIRECTIONS).mean(axis=1) < INSIDE_SHARE, DIRECTIONS)
    if not inside.any():
        return {"rays": 0, "sky": 0, "uncovered": 0}
    first = inside & hit
    escaped = [(origins[inside & ~hit], dirs[inside & ~hit])]
    if first.any():
        pick = rng.choice(np.flatnonzero(first), size=BOUNCE_RAYS)
        n = normals[pick] * np.where(np.sum(normals[pick] * dirs[pick], axis=1) > 0, -1.0, 1.0)[:, None]
        d = _sphere(rng, BOUNCE_RAYS)
        d *= np.where(np.sum(d * n, axis=1) < 0, -1.0, 1.0)[:, None]
        o = points[pick] + 1e-4 * unit * n
        hit2, _, _ = _trace(mi, mi_scene, o, d)
        escaped.append((o[~hit2], d[~hit2]))
    o, d = (np.concatenate(x) for x in zip(*escaped))
    outside = ~through_portals(o, d, portals)
    rays = int(inside.sum()) + (BOUNCE_RAYS if first.any() else 0)
    counts = {"rays": rays, "sky": int(len(o)), "uncovered": int(outside.sum())}
    if counts["uncovered"] > max(UNCOVERED_RAYS, UNCOVERED_SHARE * counts["sky"]):
        at = o[outside][0] + 0.5 * unit * d[outside][0]
        raise SceneError(f"{source}: {counts['uncovered']} of the {counts['sky']} rays from inside the room that reach "
                         f"the environment pass outside every declared portal (one passes {np.round(at, 3).tolist()}): declare every "
                         f"opening as a portal (scene.portals)")
    return counts
