"""Input attributes of a radiance regression function (RRF).

A training matrix X (N, D) is the concatenation of per-attribute columns in the order of an
``attributes`` list of (name, width) pairs. Conventions (world units, float32):

- position (3): surface point; always first (columns 0:3), partitioning uses it.
- view (3): unit vector from the surface point toward the camera.
- light (3): point-light position.
- normal (3): unit shading normal.
- diffuse (3), specular (3): BSDF albedos in [0, 1]; roughness (1).
- pose_<id> (4): the pose of a declared movable object (offset and angle, each mapped from its declared
  range to [-1, 1]; rrf.scene.poses); present only in scenes that declare movable objects, after the
  fixed attributes, ordered by name.

No Mitsuba here: the data generator produces the per-attribute arrays.
"""
from __future__ import annotations

from typing import Iterable, Mapping, Sequence

import numpy as np

#: Every attribute this code knows, in canonical column order.
ATTRIBUTES: tuple[tuple[str, int], ...] = (
    ("position", 3),
    ("view", 3),
    ("light", 3),
    ("normal", 3),
    ("diffuse", 3),
    ("specular", 3),
    ("roughness", 1),
)
WIDTHS: dict[str, int] = dict(ATTRIBUTES)
NAMES: tuple[str, ...] = tuple(n for n, _ in ATTRIBUTES)
ALWAYS_KEPT = ("position", "normal")
BSDF_PARAMS = ("diffuse", "specular", "roughness")

POSE_PREFIX = "pose_"
POSE_WIDTH = 4

Attributes = tuple[tuple[str, int], ...]


def is_pose(name: str) -> bool:
    return str(name).startswith(POSE_PREFIX) and len(str(name)) > len(POSE_PREFIX)


def width_of(name: str) -> int:
    """Column count of an attribute name (-1 if unknown)."""
    return POSE_WIDTH if is_pose(name) else WIDTHS.get(name, -1)


def canonical(names: Iterable[str]) -> list[str]:
    """``names`` in canonical column order: the fixed attributes, then pose attributes by name."""
    names = list(names)
    return [n for n in NAMES if n in names] + sorted(n for n in names if is_pose(n))


def as_attributes(names_or_pairs: Iterable) -> Attributes:
    """Normalise a list of names or (name, width) pairs into a validated attributes tuple.

    Raises ValueError naming unknown attributes, wrong widths, duplicates, or a missing/misplaced
    ``position`` (it must be first).
    """
    pairs = []
    for item in names_or_pairs:
        if isinstance(item, str):
            pairs.append((item, width_of(item)))
        else:
            name, width = item
            pairs.append((str(name), int(width)))
    unknown = [n for n, _ in pairs if width_of(n) < 0]
    if unknown:
        raise ValueError(f"unknown attribute(s) {unknown}; known: {list(NAMES)} and pose_<object id>")
    bad = [(n, w) for n, w in pairs if width_of(n) != w]
    if bad:
        raise ValueError(f"wrong attribute width(s) {bad}; expected {[(n, width_of(n)) for n, _ in bad]}")
    names = [n for n, _ in pairs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"duplicate attribute(s) {dup}")
    if not names or names[0] != "position":
        raise ValueError(f"attribute 'position' must come first, got {names}")
    return tuple(pairs)


def total_width(attributes: Sequence[tuple[str, int]]) -> int:
    return int(sum(w for _, w in attributes))


def slices(attributes: Sequence[tuple[str, int]]) -> dict[str, slice]:
    """Column slice of each attribute in X."""
    out, c = {}, 0
    for name, w in attributes:
        out[name] = slice(c, c + w)
        c += w
    return out


def _range(a: np.ndarray) -> float:
    a = np.asarray(a, dtype=np.float64)
    if a.size == 0:
        return 0.0
    return float(np.max(np.max(a, axis=0) - np.min(a, axis=0)))


def select_attributes(
    arrays: Mapping[str, np.ndarray],
    override: Sequence[str] | None = None,
    *,
    all_diffuse: bool | None = None,
    tol: float = 1e-6,
) -> Attributes:
    """Choose the attributes a scene needs from per-attribute arrays ``{name: (N, w)}``.

    With ``override`` (a list of names) exactly those are used (validated; canonical order;
    ``position`` required). Otherwise, starting from every attribute present:
    position and normal are always kept; ``view`` and ``roughness`` are dropped when every material
    is diffuse (``all_diffuse=True``, or detected as max specular albedo < tol); a BSDF parameter
    constant over the data (max - min < tol in every column) is dropped; ``light`` is dropped when
    constant (fixed light). A pose attribute (present only where the scene declares movable objects)
    is kept unless constant over the data. Returns (name, width) pairs in canonical order.
    """
    present = {k: np.asarray(v) for k, v in arrays.items()}
    unknown = [k for k in present if width_of(k) < 0]
    if unknown:
        raise ValueError(f"unknown attribute array(s) {unknown}; known: {list(NAMES)} and pose_<object id>")
    for k, v in present.items():
        if v.ndim != 2 or v.shape[1] != width_of(k):
            raise ValueError(f"attribute '{k}' must have shape (N, {width_of(k)}), got {v.shape}")
    if override is not None:
        wanted = list(override)
        bad = [n for n in wanted if width_of(n) < 0]
        if bad:
            raise ValueError(f"unknown attribute(s) in override {bad}; known: {list(NAMES)}")
        missing = [n for n in wanted if n not in present]
        if missing:
            raise ValueError(f"override names attribute(s) with no data {missing}")
        if "position" not in wanted:
            raise ValueError("override must include 'position' (partitioning uses it)")
        return tuple((n, width_of(n)) for n in canonical(wanted))

    missing = [n for n in ALWAYS_KEPT if n not in present]
    if missing:
        raise ValueError(f"required attribute(s) missing {missing}")
    if all_diffuse is None:
        spec = present.get("specular")
        all_diffuse = spec is None or spec.size == 0 or float(np.max(spec)) < tol
    chosen = []
    for name in canonical(present):
        if name in ALWAYS_KEPT:
            chosen.append(name)
            continue
        if all_diffuse and name in ("view", "roughness", "specular"):
            continue
        if name in BSDF_PARAMS or name == "light" or is_pose(name):
            if _range(present[name]) < tol:
                continue
        chosen.append(name)
    return tuple((n, width_of(n)) for n in chosen)


def assemble(arrays: Mapping[str, np.ndarray], attributes: Sequence[tuple[str, int]]) -> np.ndarray:
    """Concatenate ``arrays[name]`` in ``attributes`` order into X (N, D) float32."""
    attributes = as_attributes(attributes)
    cols, n = [], None
    for name, w in attributes:
        if name not in arrays:
            raise ValueError(f"attribute '{name}' has no data")
        a = np.asarray(arrays[name], dtype=np.float32)
        if a.ndim == 1 and w == 1:
            a = a[:, None]
        if a.ndim != 2 or a.shape[1] != w:
            raise ValueError(f"attribute '{name}' must have shape (N, {w}), got {a.shape}")
        if n is None:
            n = a.shape[0]
        elif a.shape[0] != n:
            raise ValueError(f"attribute '{name}' has {a.shape[0]} rows, expected {n}")
        cols.append(a)
    return np.ascontiguousarray(np.concatenate(cols, axis=1), dtype=np.float32)


def split(X: np.ndarray, attributes: Sequence[tuple[str, int]]) -> dict[str, np.ndarray]:
    """Inverse of :func:`assemble`: X (N, D) -> {name: (N, w)} views."""
    s = slices(attributes)
    if X.shape[-1] != total_width(attributes):
        raise ValueError(f"X has {X.shape[-1]} columns, attributes need {total_width(attributes)}")
    return {k: X[..., v] for k, v in s.items()}


def without(attributes: Sequence[tuple[str, int]], name: str) -> Attributes:
    """The attributes list with ``name`` removed (e.g. the layout of X without the light)."""
    return tuple((n, w) for n, w in attributes if n != name)
