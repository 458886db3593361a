"""The scene's own lights: what each emitter of a loaded scene is, and their direct light.

A scene has one movable point light (the built-in rooms, or an XML scene given a ``light_box``: the
RRF takes its position as input; any other emitters stay fixed beside it), or only fixed lights:
every emitter stays where the file puts it and the network learns the scene under them, with no
light input at all (an area light on a declared movable shape moves with its pose, a spot light
declared movable by its id moves by its own, rrf.scene.spot_lights). Several point
lights under one light box share one RRF by linearity (rrf.scene.point_lights). Fixed lights
may be point, spot and directional lights (delta lights: their direct light is exact, one shadow
ray per pixel and light), area emitters on any shape (rectangle, disk, sphere, mesh, ...), a
``constant`` background and an ``envmap`` (sampled lights: ``spp`` shadow rays per pixel and light
by Mitsuba's emitter sampling, :func:`fixed_direct`; an environment seen through declared windows is
sampled through them instead, rrf.scene.portals). Any other emitter type is refused by name.

Sampled direct light uses a stratified pattern (a Fibonacci lattice of ``spp`` points) shifted per
pixel and emitter by a hash of the pixel's flat index (a Cranley-Patterson rotation): the pattern
depends on the pixel only, so every frame of a still view gets the same direct image (no flicker),
and its mean over pixels converges to Mitsuba's direct light.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rrf.scene.backend import mitsuba_module
from rrf.scene.portal_sampling import light_pdf, portal_sample
from rrf.scene.validation import SceneError

#: Mitsuba emitter classes this code models, by kind; delta kinds are exact, the others sampled.
KINDS = {"PointLight": "point", "SpotLight": "spot", "DirectionalEmitter": "directional", "AreaLight": "area",
         "ConstantBackgroundEmitter": "constant", "EnvironmentMapEmitter": "envmap"}
DELTA_KINDS = ("point", "spot", "directional")
#: The light position a fixed-lights scene reports (``LoadedScene.light_position``, its degenerate
#: ``light_box`` and default light): a placeholder no light moves to, never a light of the scene.
FIXED_LIGHTS_POSITION = (0.0, 0.0, 0.0)
#: Default shadow samples per pixel of each sampled light (``render.direct_spp``; docs/results/lights.md).
DEFAULT_DIRECT_SPP = 4


@dataclass(frozen=True)
class SceneLight:
    """One emitter: ``kind`` (KINDS' values), ``name`` (its id, or for an area emitter its shape's
    id), ``shape`` (an area emitter's shape class, lower case: rectangle, disk, sphere, ..., mesh
    kinds as ``mesh``; None otherwise) and whether it moves: the one point light of a light box (its
    position is the model's light input), an area light on a declared movable shape or a spot light
    declared movable (its pose is)."""

    kind: str
    name: str
    shape: str | None = None
    movable: bool = False

    @property
    def delta(self) -> bool:
        return self.kind in DELTA_KINDS

    def describe(self) -> dict:
        return {"kind": self.kind, "name": self.name, "shape": self.shape, "movable": self.movable}


def _shape_kind(shape) -> str:
    name = shape.class_name().lower()
    return "mesh" if name.endswith("mesh") or name == "mesh" else name


def describe_lights(mi_scene, source: str) -> tuple[SceneLight, ...]:
    """Every emitter of a Mitsuba scene, fixed, in ``mi_scene.emitters()`` order. SceneError (one
    line, naming the emitter and its type) for an emitter type KINDS does not hold, and for a scene
    without emitters."""
    out = []
    for k, e in enumerate(mi_scene.emitters()):
        cls = e.class_name()
        shape = e.get_shape() if cls == "AreaLight" else None
        name = e.id() or (shape.id() if shape is not None and shape.id() else f"emitter_{k}")
        if cls not in KINDS:
            raise SceneError(f"{source}: emitter {name!r} is a {cls}, which the RRF cannot model (supported: point, spot, "
                             f"directional, area, constant, envmap); refused")
        out.append(SceneLight(KINDS[cls], name, None if shape is None else _shape_kind(shape)))
    if not out:
        raise SceneError(f"{source}: the scene has no emitter (no point emitter, no light at all): it would render black")
    return tuple(out)


def with_movable_shapes(lights: tuple, movable_ids) -> tuple:
    """``lights`` with each area light whose shape is among ``movable_ids`` (the declared movable
    objects, rrf.scene.poses) marked movable: it moves with its shape's pose, which the model takes
    as input; its direct light is sampled where the pose puts it. A spot light among them (by its
    id) likewise: its direct light stays exact at its pose."""
    ids = set(movable_ids or ())
    return tuple(SceneLight(lt.kind, lt.name, lt.shape, True) if lt.kind in ("area", "spot") and lt.name in ids
                 else lt for lt in lights)


def _find_point_light(scene, source: str):
    """The one point emitter of a scene with a movable light (a light box); SceneError when it has
    none or several (other emitters stay fixed beside it, rrf.scene.lights)."""
    emitters = list(scene.emitters())
    points = [e for e in emitters if e.class_name() == "PointLight"]
    fixed = "; without scene.light_box the scene's own lights render, fixed"
    if not points:
        others = sorted({e.class_name() for e in emitters})
        raise SceneError(f"{source}: the scene has no point emitter (a movable light needs exactly one; emitters "
                         f"{others}; a movable area light moves by declaring its shape in scene.movable){fixed}")
    if len(points) > 1:
        raise SceneError(f"{source}: the scene has {len(points)} point emitters (a light box moves exactly one; "
                         f"several movable lights are not built){fixed}")
    return points[0]


def with_movable_point(scene, source: str) -> tuple:
    """The lights of a scene with a light box: every emitter (rrf.scene.lights.describe_lights), its
    one point light marked movable."""
    point = _find_point_light(scene, source)
    lights = describe_lights(scene, source)
    k = [e for e in scene.emitters()].index(point)
    return tuple(SceneLight("point", lt.name, None, True) if i == k else lt for i, lt in enumerate(lights))


def point_light_key(params) -> str:
    """The scene-parameter prefix of the movable point light (its ``.position`` and ``.intensity.value``)."""
    keys = [k[: -len(".position")] for k in params.keys() if k.endswith(".position") and not k.startswith("sensor")]
    for k in keys:
        if k + ".intensity.value" in params.keys():
            return k
    raise SceneError("could not find the point light's parameters in the scene")


def _hash_unit(ids: np.ndarray, salt: int) -> np.ndarray:
    """(N, 2) float64 in [0, 1): two splitmix64 hashes of each integer id and ``salt``."""
    x = ids.astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15) + np.uint64((salt * 0x632BE59BD9B4E019 + 1) % (1 << 64))
    out = np.empty((len(ids), 2))
    with np.errstate(over="ignore"):
        for c in range(2):
            x = x + np.uint64(0x9E3779B97F4A7C15)
            z = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
            z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
            z = z ^ (z >> np.uint64(31))
            out[:, c] = (z >> np.uint64(11)).astype(np.float64) / float(1 << 53)
    return out


def stratified_samples(pixel_ids: np.ndarray, spp: int, salt: int) -> np.ndarray:
    """(len(pixel_ids) * spp, 2) float32 in [0, 1): each pixel's ``spp`` points, pixel-major, of a
    Fibonacci lattice ((i + 0.5) / spp, frac(i / golden ratio)) shifted modulo 1 by the pixel's own
    hash (:func:`_hash_unit` of its flat index and ``salt``, the emitter's index)."""
    spp = int(spp)
    i = np.arange(spp, dtype=np.float64)
    lattice = np.stack([(i + 0.5) / spp, np.mod(i * 0.6180339887498949, 1.0)], axis=1)
    shift = _hash_unit(np.asarray(pixel_ids, np.int64), salt)
    u = np.mod(lattice[None, :, :] + shift[:, None, :], 1.0).reshape(-1, 2)
    return np.minimum(u, np.nextafter(1.0, 0.0)).astype(np.float32)


def fixed_direct(mi_scene, si, pixel_ids: np.ndarray, spp: int, portals: tuple = ()):
    """Direct light (a Dr.Jit Color3f of N rays, unevaluated) at traced hits ``si`` (N rays; misses get only what they see) of
    every emitter of a fixed-lights scene: the emission seen along the ray (an area emitter's
    surface, the environment at a miss) plus each emitter's reflected light. A delta light: BSDF *
    cosine * its radiance over one shadow ray (exact). A sampled light: ``spp`` stratified samples
    (:func:`stratified_samples`) of both the emitter and the BSDF, combined by the power heuristic
    (multiple importance sampling, as Mitsuba's path tracer does: light sampling alone turns the
    few sky directions a window lets through into fireflies). ``pixel_ids`` (N,) flat pixel indices
    pick each pixel's pattern. ``portals`` (rrf.scene.portals.Portal each): an environment emitter's
    light sample is a point on them instead of the whole sphere. One kernel evaluates all emitters."""
    mi = mitsuba_module()
    spp = max(1, int(spp))
    total = si.emitter(mi_scene).eval(si, True)
    for k, e in enumerate(mi_scene.emitters()):
        if mi.has_flag(e.flags(), mi.EmitterFlags.Delta):
            total += delta_light(mi, mi_scene, e, si)
        else:
            infinite = mi.has_flag(e.flags(), mi.EmitterFlags.Infinite)
            total += _sampled_light(mi, mi_scene, e, si, pixel_ids, spp, k, portals if infinite else ())
    return total


_PATTERNS: dict = {}  # (pixel count, spp, salt) -> the patterns of pixels 0..n-1 (a whole frame's), as Dr.Jit arrays


def _patterns(mi, pixel_ids: np.ndarray, spp: int, salt: int):
    """(emitter sample, BSDF sample, lobe sample) Dr.Jit arrays of :func:`stratified_samples`, each a
    function of the pixel alone (a subset of pixels gets the whole frame's patterns); a
    whole frame's (pixels 0..n-1) are kept, so a still or moving view does not rebuild them."""
    ids = np.asarray(pixel_ids, np.int64)
    whole = len(ids) > 0 and ids[0] == 0 and ids[-1] == len(ids) - 1 and bool(np.all(np.diff(ids) == 1))
    key = (len(ids), spp, salt)
    if whole and key in _PATTERNS:
        return _PATTERNS[key]
    ue, ub = stratified_samples(ids, spp, 3 * salt), stratified_samples(ids, spp, 3 * salt + 1)
    lobe = stratified_samples(ids, spp, 3 * salt + 2)[:, 0]  # the BSDF lobe's pick: the pixel's own too
    out = (mi.Point2f(mi.Float(ue[:, 0]), mi.Float(ue[:, 1])), mi.Point2f(mi.Float(ub[:, 0]), mi.Float(ub[:, 1])),
           mi.Float(np.ascontiguousarray(lobe)))
    if whole:
        if len(_PATTERNS) > 8:
            _PATTERNS.clear()
        _PATTERNS[key] = out
    return out


def delta_light(mi, mi_scene, emitter, si):
    """BSDF * cosine * radiance of a delta light over one shadow ray, per ray of ``si``."""
    import drjit as dr

    active = si.is_valid()
    ds, weight = emitter.sample_direction(si, mi.Point2f(0.5, 0.5), active)
    active &= (ds.pdf > 0) & ~mi_scene.ray_test(si.spawn_ray_to(ds.p), active)
    f = si.bsdf().eval(mi.BSDFContext(), si, si.to_local(ds.d), active)
    return dr.select(active, f * weight, 0.0)


def _power(a, b):
    return a * a / (a * a + b * b)


def _sampled_light(mi, mi_scene, emitter, si, pixel_ids, spp: int, salt: int, portals: tuple = ()):
    """The mean of ``spp`` samples per ray of one sampled emitter's reflected light (:func:`_one_sample`),
    sample after sample in one kernel: each sample reads the hits as they are (no copy of them per
    sample) and its pattern's entries of every pixel (pixel-major, :func:`_patterns`)."""
    import drjit as dr

    ue, ub, lobe = _patterns(mi, pixel_ids, spp, salt)
    row = dr.arange(mi.UInt32, len(pixel_ids)) * spp
    bsdf = si.bsdf()
    both = si.is_valid()
    if not mi.has_flag(emitter.flags(), mi.EmitterFlags.Infinite):
        both &= mi.has_flag(bsdf.flags(), mi.BSDFFlags.Glossy)
    total = mi.Color3f(0.0)
    for j in range(spp):
        at = row + j
        total += _one_sample(mi, mi_scene, emitter, si, bsdf, both, dr.gather(mi.Point2f, ue, at),
                             dr.gather(mi.Point2f, ub, at), dr.gather(mi.Float, lobe, at), portals)
    return total / spp


def _one_sample(mi, mi_scene, emitter, s, bsdf, both, ue, ub, lobe, portals=()):
    """One sample per ray of one sampled emitter's reflected light. An environment or constant
    emitter: an emitter sample (a point on the ``portals`` where there are any,
    rrf.scene.portal_sampling.portal_sample) and a BSDF sample, weighted by the power heuristic. An area
    emitter: the same at glossy hits (``both``), the emitter's sample alone at the others (for a
    diffuse surface it is already the better strategy, and it saves the BSDF sample's ray)."""
    import drjit as dr

    ctx = mi.BSDFContext()
    active = s.is_valid()
    # the emitter's sample
    if portals:
        value, pdf_e, pdf_b = portal_sample(mi, mi_scene, emitter, s, bsdf, portals, ue, active)
        light = dr.select(pdf_e > 0, value * _power(pdf_e, pdf_b), 0.0)
    else:
        ds, weight = emitter.sample_direction(s, ue, active)
        on = active & (ds.pdf > 0)
        on &= ~mi_scene.ray_test(s.spawn_ray_to(ds.p), on)
        f, pdf_b = bsdf.eval_pdf(ctx, s, s.to_local(ds.d), on)
        light = dr.select(on, f * weight * dr.select(both, _power(ds.pdf, pdf_b), 1.0), 0.0)
    # the BSDF's sample, where its ray reaches this emitter
    bs, bw = bsdf.sample(ctx, s, lobe, ub, both)
    on = both & (bs.pdf > 0)
    hit = mi_scene.ray_intersect(s.spawn_ray(s.to_world(bs.wo)), on)
    on &= hit.emitter(mi_scene, on) == mi.EmitterPtr(emitter)
    if portals:  # the portals' density of the direction (0 where it passes through none)
        pdf_e = light_pdf(mi, emitter, portals, s, s.to_world(bs.wo))
    else:
        pdf_e = emitter.pdf_direction(s, mi.DirectionSample3f(mi_scene, hit, s), on)
    mis = dr.select(mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta), 1.0, _power(bs.pdf, pdf_e))
    return light + dr.select(on, bw * emitter.eval(hit, on) * mis, 0.0)
