"""Triangle meshes built in numpy for the generated scenes, and their binary PLY files.

A Mesh holds float32 positions (N, 3), int32 faces (M, 3) counter-clockwise seen from outside, and
optional uv (N, 2). No normals are written: Mitsuba smooths vertex normals over shared vertices, so
a sharp edge is made by giving each side its own vertices (boxes have four per face, lathes one ring
per profile piece). Units are world units; angles are radians unless a name says degrees.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Mesh:
    positions: np.ndarray  # (N, 3) float
    faces: np.ndarray  # (M, 3) int, counter-clockwise seen from the side the normal points to
    uv: np.ndarray | None = None  # (N, 2) float, or None

    @property
    def triangles(self) -> int:
        return int(len(self.faces))


def merge(meshes: list) -> Mesh:
    """One mesh of several (uv kept only when every part has it)."""
    offsets = np.cumsum([0] + [len(m.positions) for m in meshes[:-1]])
    pos = np.concatenate([m.positions for m in meshes])
    faces = np.concatenate([m.faces + o for m, o in zip(meshes, offsets)])
    uv = np.concatenate([m.uv for m in meshes]) if all(m.uv is not None for m in meshes) else None
    return Mesh(pos, faces, uv)


def rotation_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def moved(mesh: Mesh, offset=(0.0, 0.0, 0.0), angle_y: float = 0.0, scale=1.0) -> Mesh:
    """``mesh`` scaled (about the origin), turned by ``angle_y`` about +y, then offset."""
    p = (np.asarray(mesh.positions, np.float64) * np.asarray(scale, np.float64)) @ rotation_y(angle_y).T
    return Mesh(p + np.asarray(offset, np.float64), mesh.faces, mesh.uv)


def box(lo, hi) -> Mesh:
    """An axis-aligned box from corner ``lo`` to ``hi``: 6 faces of 4 own vertices, uv 0..1 per face."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    quads = []
    for axis in range(3):
        a, b = [k for k in range(3) if k != axis]
        for side in (0, 1):
            q = np.empty((4, 3))
            q[:, axis] = (lo, hi)[side][axis]
            q[:, a] = [lo[a], hi[a], hi[a], lo[a]]
            q[:, b] = [lo[b], lo[b], hi[b], hi[b]]
            n = np.cross(q[1] - q[0], q[2] - q[0])
            outward = np.zeros(3)
            outward[axis] = 1.0 if side else -1.0
            quads.append(q if np.dot(n, outward) > 0 else q[::-1])
    pos = np.concatenate(quads)
    faces = np.array([[4 * k, 4 * k + 1, 4 * k + 2] for k in range(6)] + [[4 * k, 4 * k + 2, 4 * k + 3] for k in range(6)])
    uv = np.tile([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], (6, 1))
    return Mesh(pos, faces, uv)


def _grid_faces(rows: int, cols: int, wrap: bool) -> np.ndarray:
    """Faces of a (rows, cols) vertex grid, two triangles per cell; ``wrap`` joins the last column to
    the first (a closed ring)."""
    r, c = np.meshgrid(np.arange(rows - 1), np.arange(cols if wrap else cols - 1), indexing="ij")
    c1 = (c + 1) % cols
    a, b, d, e = r * cols + c, r * cols + c1, (r + 1) * cols + c, (r + 1) * cols + c1
    return np.concatenate([np.stack([a, d, b], -1).reshape(-1, 3), np.stack([b, d, e], -1).reshape(-1, 3)])


def lathe(pieces: list, segments: int) -> Mesh:
    """A surface of revolution about +y. ``pieces``: profiles, each an (n, 2) array of (radius, y)
    points; each piece gets its own vertex rings (a sharp edge between pieces). A wall drawn bottom to
    top faces away from the axis, top to bottom toward it; a disk drawn outward from the axis faces
    down, inward faces up."""
    t = 2.0 * np.pi * np.arange(segments) / segments
    parts = []
    for prof in pieces:
        prof = np.asarray(prof, np.float64)
        r, y = prof[:, :1], prof[:, 1:]
        pos = np.stack([r * np.cos(t), np.broadcast_to(y, (len(prof), segments)), r * np.sin(t)], -1)
        parts.append(Mesh(pos.reshape(-1, 3), _grid_faces(len(prof), segments, wrap=True)))
    return without_degenerate(merge(parts))


def without_degenerate(m: Mesh) -> Mesh:
    """``m`` without its zero-area triangles (a lathe's ring on the axis makes one per cell)."""
    t = np.asarray(m.positions, np.float64)[m.faces]
    area = np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    return Mesh(m.positions, m.faces[area > 1e-14], m.uv)


def tube(points: np.ndarray, radius, sides: int) -> Mesh:
    """A tube of ``sides`` sides along a polyline (n, 3), radius per point or one radius; open ends."""
    p = np.asarray(points, np.float64)
    rad = np.broadcast_to(np.asarray(radius, np.float64), (len(p),))
    tan = np.gradient(p, axis=0)
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    ref = np.where(np.abs(tan[:, 1:2]) < 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    u = np.cross(tan, ref)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(tan, u)
    t = 2.0 * np.pi * np.arange(sides) / sides
    ring = np.cos(t)[None, :, None] * u[:, None] + np.sin(t)[None, :, None] * v[:, None]
    pos = p[:, None] + rad[:, None, None] * ring
    return Mesh(pos.reshape(-1, 3), _grid_faces(len(p), sides, wrap=True)[:, ::-1])


def write_ply(path: str, mesh: Mesh) -> None:
    """Binary little-endian PLY: float32 x, y, z (and u, v), faces as uchar count + int32 indices."""
    n, m = len(mesh.positions), len(mesh.faces)
    props = ["x", "y", "z"] + (["u", "v"] if mesh.uv is not None else [])
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {n}"]
    header += [f"property float {p}" for p in props]
    header += [f"element face {m}", "property list uchar int vertex_indices", "end_header", ""]
    cols = [mesh.positions] + ([mesh.uv] if mesh.uv is not None else [])
    verts = np.ascontiguousarray(np.concatenate(cols, axis=1).astype("<f4"))
    faces = np.zeros(m, dtype=[("n", "u1"), ("i", "<i4", (3,))])
    faces["n"] = 3
    faces["i"] = mesh.faces
    with open(path, "wb") as fh:
        fh.write("\n".join(header).encode("ascii"))
        fh.write(verts.tobytes())
        fh.write(faces.tobytes())
