"""Analytic unshadowed light of polygonal area emitters, for the ratio estimator of their direct light.

A one-sided area emitter of uniform radiance L on a rectangle or a small triangle mesh lights a
Lambertian point x (normal n) with, unshadowed, ``f * L * C(x)``, where ``C(x) = integral of
cos(theta) d omega`` over the emitter's polygons clipped to x's upper hemisphere. ``C`` has a closed
form (Lambert's polygon formula): ``C = 1/2 |sum over edges (a, b) of angle(a, b) * n . (a x b) / |a x b||``
with a, b the edge's endpoints relative to x.

The direct light's estimate is then ``f * L * C(x) * R`` with ``R = sum_j w_j V_j / sum_j w_j`` over
the pixel's shadow samples j (w_j: the sample's unshadowed weight, V_j: its visibility), the ratio
estimator of shadowed to unshadowed light (consistent; exact where the light is wholly visible or
wholly hidden). Its noise is left only in penumbrae. rrf.scene.lights uses it per pixel where the
surface is purely diffuse and keeps the plain estimator elsewhere.

Emitters served: ``AreaLight`` with a uniform radiance on a ``Rectangle`` or on a mesh of at most
:data:`MAX_TRIANGLES` triangles. Geometry is read from the scene at every call, so a movable
emitter's shape is where its pose put it. Lengths are world units; a triangle is a quad whose last
vertex repeats its first (the zero-length edge adds nothing).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Meshes above this many triangles keep the plain estimator (the closed form costs per triangle).
MAX_TRIANGLES = 64


@dataclass(frozen=True)
class Polygons:
    """An emitter's polygons: ``corners`` (P, 4, 3) world units, wound so that ``fronts`` (P, 3), the
    emitting side's unit normals, is their right-hand normal; ``radiance`` (3,) RGB, uniform."""

    corners: np.ndarray
    fronts: np.ndarray
    radiance: np.ndarray


def _rectangle(mi, shape, params) -> np.ndarray:
    m = np.asarray(params["to_world"].matrix, np.float64).reshape(4, 4)
    local = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [1, 1, 0, 1], [-1, 1, 0, 1]], np.float64)
    corners = (local @ m.T)[None, :, :3]
    # the emitting side is Mitsuba's normal of the rectangle (mirroring transforms, flip_normals)
    normal = np.asarray(shape.sample_position(0.0, mi.Point2f(0.5, 0.5)).n, np.float64).ravel()
    wind = np.cross(corners[0, 1] - corners[0, 0], corners[0, 2] - corners[0, 0])
    return corners if wind @ normal >= 0 else corners[:, ::-1]


def _mesh_quads(params) -> np.ndarray | None:
    v = np.asarray(params["vertex_positions"], np.float64).reshape(-1, 3)
    f = np.asarray(params["faces"], np.int64).reshape(-1, 3)
    if len(f) > MAX_TRIANGLES:
        return None
    tri = v[f]
    if "vertex_normals" in params.keys() and len(np.asarray(params["vertex_normals"])) == v.size:
        # the emitting side is the shading normal's (Mitsuba's area emitter): flip triangles wound against it
        vn = np.asarray(params["vertex_normals"], np.float64).reshape(-1, 3)[f].sum(1)
        wind = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        flip = np.einsum("ij,ij->i", wind, vn) < 0
        tri[flip] = tri[flip][:, ::-1]
    return np.concatenate([tri, tri[:, :1]], axis=1)


def polygons_of(mi, emitter) -> Polygons | None:
    """The emitter's :class:`Polygons`, or None where the closed form does not serve it (not an
    area light, a radiance texture that varies, another shape, a mesh above :data:`MAX_TRIANGLES`)."""
    if emitter.class_name() != "AreaLight":
        return None
    keys = mi.traverse(emitter)
    if "radiance.value" not in keys.keys():
        return None
    shape = emitter.get_shape()
    params = mi.traverse(shape)
    if shape.class_name() == "Rectangle":
        corners = _rectangle(mi, shape, params)
    elif "vertex_positions" in params.keys() and "faces" in params.keys():
        corners = _mesh_quads(params)
    else:
        return None
    if corners is None:
        return None
    wind = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    area = np.linalg.norm(wind, axis=1)
    keep = area > 0
    if not keep.any():
        return None
    radiance = np.broadcast_to(np.asarray(keys["radiance.value"], np.float64).ravel(), (3,)).copy()
    return Polygons(corners[keep], wind[keep] / area[keep, None], radiance)


def _edge(dr, n, a, b):
    """angle(a, b) * n . (a x b) / |a x b| (0 for parallel a, b)."""
    c = dr.cross(a, b)
    s = dr.norm(c)
    return dr.select(s > 0, dr.atan2(s, dr.dot(a, b)) * dr.dot(n, c) / dr.maximum(s, 1e-30), 0.0)


def opaque_vector(mi, v):
    """A Dr.Jit Vector3f of the 3 numbers ``v`` passed to the kernel as values, not compiled into it:
    a light that moves does not recompile the kernels that read it."""
    import drjit as dr

    return mi.Vector3f(*(dr.opaque(mi.Float, float(c)) for c in v))


def cosine_integral(mi, polys: Polygons, x, n):
    """C(x) (a Dr.Jit Float per point): the cosine-weighted solid angle of ``polys`` from points ``x``
    (Point3f) with unit normals ``n`` (Vector3f), over the part above each point's horizon and only
    from the emitting side; 0 behind the emitter or below the horizon. The corners are opaque
    (:func:`opaque_vector`)."""
    import drjit as dr

    total = mi.Float(0.0)
    for corners, front in zip(polys.corners, polys.fronts):
        rel = [opaque_vector(mi, c) - x for c in corners]
        height = [dr.dot(v, n) for v in rel]
        sum_ = mi.Float(0.0)
        leave, enter = mi.Vector3f(0.0), mi.Vector3f(0.0)
        crossed = mi.Bool(False)
        for k in range(len(rel)):
            a, b, ha, hb = rel[k], rel[(k + 1) % len(rel)], height[k], height[(k + 1) % len(rel)]
            up_a, up_b = ha > 0, hb > 0
            t = ha / dr.select(ha != hb, ha - hb, 1.0)
            cut = a + (b - a) * t  # where the edge meets the horizon
            p, q = dr.select(up_a, a, cut), dr.select(up_b, b, cut)
            sum_ += dr.select(up_a | up_b, _edge(dr, n, p, q), 0.0)
            leave = dr.select(up_a & ~up_b, cut, leave)
            enter = dr.select(~up_a & up_b, cut, enter)
            crossed |= up_a != up_b
        sum_ += dr.select(crossed, _edge(dr, n, leave, enter), 0.0)  # along the horizon
        facing = dr.dot(rel[0], opaque_vector(mi, front)) < 0  # x on the emitting side of the polygon
        total += dr.select(facing, 0.5 * dr.abs(sum_), 0.0)
    return total


def cosine_integral_reference(corners: np.ndarray, front: np.ndarray, x: np.ndarray, n: np.ndarray,
                              samples: int = 200_000, seed: int = 0) -> float:
    """C(x) of one polygon by Monte Carlo over its area in float64 (tests): mean of
    max(cos at x, 0) * max(cos at the light, 0) / d^2 times the area."""
    rng = np.random.default_rng(seed)
    tri = [(corners[0], corners[1], corners[2]), (corners[0], corners[2], corners[3])]
    total = 0.0
    for a, b, c in tri:
        area = 0.5 * np.linalg.norm(np.cross(b - a, c - a))
        if area == 0:
            continue
        u, v = rng.random(samples), rng.random(samples)
        flip = u + v > 1
        u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
        y = a + u[:, None] * (b - a) + v[:, None] * (c - a)
        d = y - x
        r2 = np.einsum("ij,ij->i", d, d)
        w = d / np.sqrt(r2)[:, None]
        g = np.maximum(w @ n, 0) * np.maximum(-(w @ front), 0) / r2
        total += area * g.mean()
    return float(total)
