"""Input attributes of a radiance regression function (RRF).

A training matrix X (N, D) is the concatenation of per-attribute columns in the order of an
``attributes`` list of (name, width) pairs. Conventions (world units, float32):

- position (3): surface point; always first (columns 0:3), partitioning uses it.
- view (3): unit vector from the surface point toward the camera.
- light (3): point-light position.
- to_light (4): derived from position and light (:func:`to_light`): the unit vector from the surface
  point toward the light (3) and the natural log of their distance (1, log world units). Kept wherever
  ``light`` is: a tanh network builds the inverse-square falloff and the direction toward a nearby
  light poorly from two absolute positions (docs/design.md, "Radiance regression functions"; figures in docs/results/rrf-quality.md).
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
    ("to_light", 4),
    ("normal", 3),
    ("diffuse", 3),
    ("specular", 3),
    ("roughness", 1),
)
WIDTHS: dict[str, int] = dict(ATTRIBUTES)
NAMES: tuple[str, ...] = tuple(n for n, _ in ATTRIBUTES)
ALWAYS_KEPT = ("position", "normal")
BSDF_PARAMS = ("diffuse", "specular", "roughness")

#: Derived attributes: computed from the attributes named here (never stored in training data).
DERIVED: dict[str, tuple[str, ...]] = {"to_light": ("position", "light")}
#: Smallest distance to the light :func:`to_light` divides by and takes the log of (world units).
TO_LIGHT_MIN_DISTANCE = 1e-6

POSE_PREFIX = "pose_"
POSE_WIDTH = 4

Attributes = tuple[tuple[str, int], ...]


def to_light(position, light, xp=np, axis: int = -1):
    """(..., 4) along ``axis``: the unit vector from ``position`` toward ``light`` and the log of
    their distance (``xp`` numpy or jax.numpy; positions and lights (..., 3) along ``axis``,
    broadcasting). Distances below TO_LIGHT_MIN_DISTANCE count as that distance; the norm is taken of
    the offset scaled by its largest component, so a light 1e30 units away gives finite columns."""
    d = xp.asarray(light, xp.float32) - xp.asarray(position, xp.float32)
    m = xp.maximum(xp.max(xp.abs(d), axis=axis, keepdims=True), xp.float32(TO_LIGHT_MIN_DISTANCE))
    e = d / m  # components in [-1, 1]
    n = xp.sqrt(xp.sum(e * e, axis=axis, keepdims=True))
    r = xp.maximum(m * n, xp.float32(TO_LIGHT_MIN_DISTANCE))
    u = e / xp.where(n > 0, n, xp.float32(1.0))  # a light at the point: direction 0
    return xp.concatenate([u, xp.log(r)], axis=axis)


def with_derived(arrays: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``arrays`` plus ``to_light`` (the one entry of DERIVED) when it holds position and light and lacks it."""
    out = dict(arrays)
    if "to_light" not in out and "position" in out and "light" in out:
        out["to_light"] = to_light(np.asarray(out["position"], np.float32).reshape(-1, 3),
                                   np.asarray(out["light"], np.float32).reshape(-1, 3))
    return out


def light_block(attributes: Sequence[tuple[str, int]]) -> tuple[int, bool]:
    """(column where the light's columns start, -1 without a light; whether ``to_light`` follows
    them). The renderer's X lacks this block (:func:`without` the light); its kernel inserts it per
    light."""
    s = slices(attributes)
    if "light" not in s:
        return -1, False
    has = "to_light" in s
    if has and s["to_light"].start != s["light"].stop:
        raise ValueError("attribute 'to_light' must follow 'light'")
    return s["light"].start, has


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
    for name, sources in DERIVED.items():
        missing = [src for src in sources if name in names and src not in names]
        if missing:
            raise ValueError(f"attribute '{name}' is derived from {list(sources)}: add {missing}")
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
    to_light: bool = True,
) -> Attributes:
    """Choose the attributes a scene needs from per-attribute arrays ``{name: (N, w)}``.

    With ``override`` (a list of names) exactly those are used (validated; canonical order;
    ``position`` required). Otherwise, starting from every attribute present:
    position and normal are always kept; ``view`` and ``roughness`` are dropped when every material
    is diffuse (``all_diffuse=True``, or detected as max specular albedo < tol); a BSDF parameter
    constant over the data (max - min < tol in every column) is dropped; ``light`` is dropped when
    constant (fixed light). A pose attribute (present only where the scene declares movable objects)
    is kept unless constant over the data. The derived ``to_light`` is added wherever ``light`` is
    kept (``to_light=False``: never). Returns (name, width) pairs in canonical order.
    """
    present = with_derived({k: np.asarray(v) for k, v in arrays.items()})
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
        return as_attributes(canonical(wanted))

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
        if name in DERIVED and not all(src in chosen for src in DERIVED[name]):
            continue  # derived from an attribute that was dropped (a fixed light): constant too
        if name == "to_light" and not to_light:
            continue
        chosen.append(name)
    return tuple((n, width_of(n)) for n in chosen)


def assemble(arrays: Mapping[str, np.ndarray], attributes: Sequence[tuple[str, int]]) -> np.ndarray:
    """Concatenate ``arrays[name]`` in ``attributes`` order into X (N, D) float32 (derived
    attributes computed from their sources when ``arrays`` lacks them)."""
    attributes = as_attributes(attributes)
    arrays = with_derived(arrays) if any(n in DERIVED and n not in arrays for n, _ in attributes) else arrays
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
    """The attributes list with ``name`` and the attributes derived from it removed (e.g. the layout
    of X without the light: no ``to_light`` either)."""
    return tuple((n, w) for n, w in attributes if n != name and name not in DERIVED.get(n, ()))
