"""What every built-in room shares: its defaults (boxes, light, camera, movable ranges) and its
walls closed from inside.

Units: world units of Mitsuba's Cornell box ([-1, 1]^3 room). Light intensity is radiant intensity
(W/sr, linear RGB). Boxes are ``[[x0, y0, z0], [x1, y1, z1]]``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class SceneDefaults:
    """Boxes and the default camera/light of a scene."""

    light_box: list
    camera_box: list
    target_box: list
    light: list
    light_intensity: list
    camera_origin: list
    camera_target: list
    camera_up: list = field(default_factory=lambda: [0.0, 1.0, 0.0])
    camera_fov: float = 40.0
    movable: tuple = ()  # ids of the objects the main job and the benchmarks move
    # Their declared ranges when a config sets scene.movable_builtin (rrf.scene.poses): per id the offset
    # box (world units, min/max corner) and the angle range (degrees about the vertical axis through the
    # rest pivot). Covers the main job's motion (offset (0, 0, object_sweep), angle 0..120*object_sweep deg)
    # up to object_sweep = 0.32; the x and y offsets are not declared (the box slides on the floor).
    movable_ranges: dict = field(default_factory=dict)
    # the last part of the scene's fingerprint ``builtin:NAME:<version>``: v3 (walls closed from inside)
    # for the hand-made rooms, the hash of the generator's parameters and code for generated scenes
    version: str = "v3"


def rgb(v):
    return {"type": "rgb", "value": list(v)}


SNAP = 1e-6  # world units: wall corners are rounded to this grid, so walls that meet share bit-identical corners
# Width of the strip that closes each seam, as a fraction of the room's half side (half the largest side of
# its walls' box: 1 in the built-in [-1, 1]^3 rooms, so 2e-4 world units there): >> float32 ray error, << a pixel.
STRIP = 2e-4
_LOCAL_CORNERS = ((-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0))  # a rectangle's corners, counter-clockwise


def wall_corners(to_world) -> np.ndarray:
    """World corners (4, 3) of the rectangle ``to_world`` maps [-1, 1]^2 (z = 0) onto, snapped to the
    SNAP grid (a rotation by 90 degrees leaves terms like -4.4e-8 that would hide shared corners)."""
    M = np.array(to_world.matrix, np.float64).reshape(4, 4)
    local = np.array([[x, y, 0.0, 1.0] for x, y in _LOCAL_CORNERS])
    return np.round((local @ M.T)[:, :3] / SNAP) * SNAP


def _seam_strips(walls: dict) -> dict:
    """Per wall, the triangles (each 3 x 3 world points, counter-clockwise seen from the room) that
    close its seams from inside.

    Where two walls share an edge (two identical snapped corners) the first of them (dict order) gets
    a chamfer strip STRIP (times the room's half side) wide across the inside corner: one long edge lies on each wall's inside
    face, so the seam line lies behind the strip for every ray from inside the room, and a ray that
    slips past a strip's edge meets a wall's interior there (STRIP from that wall's own edge), never
    the seam. The strips of a three-wall corner cross each other, so no gap opens there. Where a
    seam ends at the open side of the room a triangle caps the strip's end, so rays entering the
    open side cannot reach the seam through the strip's end either. Everything lies inside the room.
    """
    tris = {k: [] for k in walls}
    names = list(walls)
    every = np.concatenate([c for c, _ in walls.values()]) if walls else np.zeros((1, 3))
    strip = STRIP * 0.5 * float(np.max(every.max(0) - every.min(0)))
    key = lambda p: tuple(np.round(p / SNAP).astype(np.int64))  # noqa: E731
    for i, ka in enumerate(names):
        ca, na = walls[ka]
        for kb in names[i + 1:]:
            cb, nb = walls[kb]
            shared = [p for p in ca if any(key(p) == key(q) for q in cb)]
            if len(shared) != 2:
                continue
            p0, p1 = shared
            inward = lambda c: c.mean(0) - (p0 + p1) / 2  # noqa: E731  (in the wall's plane, away from the seam)
            ua, ub = (v / np.linalg.norm(v) for v in (inward(ca), inward(cb)))
            quad = [p0 + strip * ua, p1 + strip * ua, p1 + strip * ub, p0 + strip * ub]
            room = na + nb  # both walls face into the room
            if np.dot(np.cross(quad[1] - quad[0], quad[2] - quad[0]), room) < 0:
                quad = quad[::-1]
            tris[ka] += [np.array([quad[0], quad[1], quad[2]]), np.array([quad[0], quad[2], quad[3]])]
            for p, other in ((p0, p1), (p1, p0)):  # an end no third wall meets: the room's open side
                if sum(any(key(p) == key(q) for q in walls[k][0]) for k in names) > 2:
                    continue
                cap = np.array([p, p + strip * ua, p + strip * ub])
                if np.dot(np.cross(cap[1] - cap[0], cap[2] - cap[0]), p - other) < 0:
                    cap = cap[::-1]  # faces out of the room, toward the cameras at its open side
                tris[ka].append(cap)
    return tris


def _wall_mesh(mi, to_world, corners: np.ndarray, extra: list, bsdf):
    """A wall rectangle as a mesh: its snapped corners (same winding, so the same normal; the
    rectangle's uv) plus the triangles of the seam strips it owns, all with its BSDF."""

    inv = np.linalg.inv(np.array(to_world.matrix, np.float64).reshape(4, 4))
    pts = np.concatenate([corners] + [t for t in extra]) if extra else corners
    local = (np.c_[pts, np.ones(len(pts))] @ inv.T)[:, :2]
    uv = np.clip((local + 1.0) * 0.5, 0.0, 1.0)  # Mitsuba's rectangle: uv = (local + 1) / 2
    faces = [[0, 1, 2], [0, 2, 3]] + [[4 + 3 * k, 5 + 3 * k, 6 + 3 * k] for k in range(len(extra))]
    props = mi.Properties()
    props["bsdf"] = bsdf
    mesh = mi.Mesh("wall", len(pts), len(faces), props=props, has_vertex_normals=False, has_vertex_texcoords=True)
    params = mi.traverse(mesh)
    # flat buffers of the variant's own array types (scalar variants have no Point3f from an ndarray)
    flat = lambda key, a: type(params[key])(np.ascontiguousarray(a).ravel())  # noqa: E731
    params["vertex_positions"] = flat("vertex_positions", pts.astype(np.float32))
    params["faces"] = flat("faces", np.array(faces, np.uint32))
    params["vertex_texcoords"] = flat("vertex_texcoords", uv.astype(np.float32))
    params.update()
    return mesh


def closed_room(mi, d: dict) -> dict:
    """Close a room's seams from inside (no geometry outside the room): every wall rectangle becomes a
    mesh with its snapped corners and the seam strips it owns (``_seam_strips``).

    As plain rectangles, exact pixel-centre rays through the line where two walls meet missed both
    (each wall's |u|, |v| <= 1 test rounds in its own frame) and saw the void; snapped, shared
    corners alone do not fix it (Mitsuba's triangle test is not watertight across meshes: such rays
    still pass between them). Each wall keeps its id (its key) and its BSDF (a ``ref``'s parameters:
    Mitsuba resolves no ``ref`` to an already loaded object, so the walls naming one share their own
    instance of it)."""
    rects = {k: v for k, v in d.items() if isinstance(v, dict) and v.get("type") == "rectangle"}
    walls = {}
    for k, v in rects.items():
        c = wall_corners(v["to_world"])
        n = np.cross(c[1] - c[0], c[2] - c[0])
        walls[k] = (c, n / np.linalg.norm(n))
    strips = _seam_strips(walls)
    shared = {}
    for k, v in rects.items():
        b = v.get("bsdf", {"type": "diffuse"})
        if b.get("type") == "ref":
            if b["id"] not in shared:
                shared[b["id"]] = mi.load_dict(d[b["id"]])
            bsdf = shared[b["id"]]
        else:
            bsdf = mi.load_dict(b)
        d[k] = _wall_mesh(mi, v["to_world"], walls[k][0], strips[k], bsdf)
    return d


def point_light(position, intensity) -> dict:
    return {"type": "point", "position": list(position), "intensity": rgb(intensity)}


