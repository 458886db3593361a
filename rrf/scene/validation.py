"""Checks of what a user gives a scene: its sampling boxes, its fov range and its meshes' arrays.

Below every other scene module (it needs only NumPy), so loading a scene, drawing training views and
reading a boxes sidecar share one check each and one error type. What a mesh may hold and why:
docs/scenes.md ("Refused").
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np


class SceneError(ValueError):
    """A scene file or scene description is unusable; the message is one line."""


def validate_box(name: str, box) -> np.ndarray:
    """A (2, 3) float64 box [lo, hi]; lo == hi along an axis is allowed (a fixed coordinate)."""
    try:
        b = np.asarray(box, np.float64)
    except (TypeError, ValueError):
        raise SceneError(f"{name} must be [[x0,y0,z0],[x1,y1,z1]], got {box!r}") from None
    if b.shape != (2, 3):
        raise SceneError(f"{name} must be [[x0,y0,z0],[x1,y1,z1]], got shape {b.shape if b.ndim else 'scalar'}")
    if not np.isfinite(b).all():
        raise SceneError(f"{name} has non-finite corners")
    if (b[1] < b[0]).any():
        axes = ",".join("xyz"[i] for i in np.nonzero(b[1] < b[0])[0])
        raise SceneError(f"{name} is inverted along {axes} (hi < lo)")
    return b


def check_fov_range(fov_range, name: str = "scene.fov_range") -> tuple[float, float]:
    """(lo, hi) horizontal degrees with 0 < lo <= hi < 180, or a one-line ValueError."""
    try:
        lo, hi = (float(v) for v in fov_range)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be [lo, hi] in degrees, got {fov_range!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo <= hi < 180.0):
        raise ValueError(f"{name} must satisfy 0 < lo <= hi < 180 degrees, got [{lo:g}, {hi:g}]")
    return lo, hi


class MeshDefects(NamedTuple):
    """What a mesh's arrays hold that a G-buffer cannot use: counts of its triangles (``triangles``),
    zero-area triangles (``zero_area``: repeated indices or collinear corners, area exactly 0 from
    the stored float32 positions), vertices (``vertices``), vertices with a non-finite position
    (``bad_positions``) and vertices of a triangle of non-zero area whose shading normal is not
    finite (``bad_normals``: NaN, inf, or a zero normal that Mitsuba's normalisation made NaN)."""

    triangles: int
    zero_area: int
    vertices: int
    bad_positions: int
    bad_normals: int


def mesh_defects(positions, faces, normals=None) -> MeshDefects:
    """:class:`MeshDefects` of a triangle mesh: positions (V, 3), faces (F, 3) vertex indices,
    normals (V, 3) or None (no shading normals: the geometric normal, always defined)."""
    p = np.asarray(positions, np.float64).reshape(-1, 3)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    finite = np.isfinite(p).all(axis=1)
    cross = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]) if len(f) else np.zeros((0, 3))
    with np.errstate(invalid="ignore"):
        zero = ~(np.abs(cross).max(axis=1) > 0) & finite[f].all(axis=1) if len(f) else np.zeros(0, bool)
    bad_normals = 0
    if normals is not None and len(f):
        n = np.asarray(normals, np.float64).reshape(-1, 3)
        used = np.zeros(len(p), bool)
        used[f[~zero].ravel()] = True
        bad_normals = int((used & ~np.isfinite(n).all(axis=1)).sum())
    return MeshDefects(len(f), int(zero.sum()), len(p), int((~finite).sum()), bad_normals)


def _ply_vertices(path: str) -> tuple[np.ndarray, np.ndarray | None] | None:
    """(positions (V, 3), normals (V, 3) or None) of a PLY file whose first element is its vertices
    with scalar properties (ASCII or binary); None for any other layout."""
    types = {"char": "i1", "uchar": "u1", "short": "i2", "ushort": "u2", "int": "i4", "uint": "u4",
             "float": "f4", "double": "f8", "int8": "i1", "uint8": "u1", "int16": "i2", "uint16": "u2",
             "int32": "i4", "uint32": "u4", "float32": "f4", "float64": "f8"}
    with open(path, "rb") as fh:
        if fh.readline().strip() != b"ply":
            return None
        fmt, count, props, element = None, 0, [], None
        while True:
            line = fh.readline()
            if not line:
                return None
            words = line.decode("ascii", "replace").split()
            if not words or words[0] in ("comment", "obj_info"):
                continue
            if words[0] == "end_header":
                break
            if words[0] == "format":
                fmt = words[1]
            elif words[0] == "element":
                element = words[1] if element is None else "later"
                count = int(words[2]) if element == "vertex" else count
            elif words[0] == "property" and element == "vertex":
                if words[1] == "list" or words[1] not in types:
                    return None
                props.append((words[2], types[words[1]]))
        if element is None or not props:
            return None
        if fmt == "ascii":
            rows = np.loadtxt(fh, max_rows=count, ndmin=2)[:, :len(props)]
            table = {name: rows[:, k] for k, (name, _) in enumerate(props)}
        else:
            order = "<" if fmt == "binary_little_endian" else ">"
            data = np.frombuffer(fh.read(), np.dtype([(n, order + t) for n, t in props]), count=count)
            table = {name: data[name] for name, _ in props}
    names = set(table)
    if not {"x", "y", "z"} <= names:
        return None
    pos = np.stack([table[c] for c in "xyz"], axis=1).astype(np.float64)
    nrm = np.stack([table[c] for c in ("nx", "ny", "nz")], axis=1).astype(np.float64) if {"nx", "ny", "nz"} <= names else None
    return pos, nrm


def _obj_vertices(path: str) -> tuple[np.ndarray, np.ndarray | None]:
    """(positions (V, 3), normals (N, 3) or None) of an OBJ file's ``v`` and ``vn`` lines."""
    pos, nrm = [], []
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            words = line.split()
            if words and words[0] in ("v", "vn"):
                vals = [float(w) for w in words[1:4]]
                (pos if words[0] == "v" else nrm).append(vals + [0.0] * (3 - len(vals)))
    return np.array(pos, np.float64).reshape(-1, 3), (np.array(nrm, np.float64).reshape(-1, 3) if nrm else None)


def mesh_file_problem(path: str) -> str | None:
    """What makes a PLY or OBJ file's vertices unusable, read from the file itself ("3 of 8 vertices
    with a non-finite position (NaN or inf)", "2 of 8 vertex normals that are not finite"); None when
    they are finite or the file cannot be read this way. Mitsuba refuses such a file without saying
    how much of it is bad."""
    try:
        low = path.lower()
        read = _ply_vertices(path) if low.endswith(".ply") else _obj_vertices(path) if low.endswith(".obj") else None
    except (OSError, ValueError):
        return None
    if read is None:
        return None
    pos, nrm = read
    bad = int((~np.isfinite(pos).all(axis=1)).sum())
    bad_n = 0 if nrm is None else int((~np.isfinite(nrm).all(axis=1)).sum())
    if bad:
        return f"{bad} of {len(pos)} vertices with a non-finite position (NaN or inf)"
    if bad_n:
        return f"{bad_n} of {len(nrm)} vertex normals that are not finite"
    return None


def check_meshes(source: str, meshes) -> str | None:
    """Refuse (SceneError) the first mesh of ``meshes`` ((object id, positions, faces, normals or
    None) each, as Mitsuba holds them) with a non-finite vertex position or a shading normal that
    is not finite on a triangle rays can hit (its G-buffer normal would be undefined). Zero-area
    triangles are tolerated: Mitsuba's rays never hit them and its computed vertex normals leave
    them out; the one-line warning about them is returned (None when there are none)."""
    zero = []
    for oid, pos, faces, nrm in meshes:
        d = mesh_defects(pos, faces, nrm)
        if d.bad_positions:
            raise SceneError(f"{source}: shape {oid!r} has {d.bad_positions} of {d.vertices} vertices with a "
                             "non-finite position (NaN or inf); refused")
        if d.bad_normals:
            raise SceneError(f"{source}: shape {oid!r} has {d.bad_normals} of {d.vertices} vertex normals that are not "
                             "finite (NaN, inf, or zero before normalisation) on triangles rays hit: its G-buffer "
                             "normal would be undefined; refused")
        if d.zero_area:
            zero.append((oid, d.zero_area, d.triangles))
    if not zero:
        return None
    first = ", ".join(f"{oid!r} {z} of {t}" for oid, z, t in zero[:3]) + (f", and {len(zero) - 3} more" if len(zero) > 3 else "")
    return (f"{source}: {len(zero)} mesh(es) have zero-area triangles ({first}); tolerated: rays never hit them "
            "and no normal or attribute depends on them")
