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
from rrf.scene.polygon_lights import cosine_integral, polygons_of
from rrf.scene.portal_sampling import light_pdf, portal_sample, portal_tables
from rrf.scene.validation import SceneError

#: Mitsuba emitter classes this code models, by kind; delta kinds are exact, the others sampled.
KINDS = {"PointLight": "point", "SpotLight": "spot", "DirectionalEmitter": "directional", "AreaLight": "area",
         "ConstantBackgroundEmitter": "constant", "EnvironmentMapEmitter": "envmap"}
DELTA_KINDS = ("point", "spot", "directional")
#: The light position a fixed-lights scene reports (``LoadedScene.light_position``, its degenerate
#: ``light_box`` and default light): a placeholder no light moves to, never a light of the scene.
FIXED_LIGHTS_POSITION = (0.0, 0.0, 0.0)
#: Default shadow samples per pixel of each area light (``render.direct_spp``; docs/results/lights.md:
#: the fewest whose noise on the benchmark's area-lit rooms stays below the RRF's indirect error).
DEFAULT_DIRECT_SPP = 6
#: Default samples per pixel of each environment or constant emitter (``render.environment_spp``;
#: docs/results/lights.md: an environment sample costs several area-light samples, and needs more).
DEFAULT_ENVIRONMENT_SPP = 8
#: Default extra shadow samples per pixel where a polygonal area light's first ``direct_spp`` samples
#: disagree on its visibility (``render.penumbra_spp``; 0: none; rrf.scene.polygon_lights).
DEFAULT_PENUMBRA_SPP = 16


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


def fixed_direct(mi_scene, si, pixel_ids: np.ndarray, spp: int, portals: tuple = (), penumbra_spp: int = 0,
                 environment_spp: int | None = None):
    """Direct light (a Dr.Jit Color3f of N rays, unevaluated) at traced hits ``si`` (N rays; misses get only what they see) of
    every emitter of a fixed-lights scene: the emission seen along the ray (an area emitter's
    surface, the environment at a miss) plus each emitter's reflected light. A delta light: BSDF *
    cosine * its radiance over one shadow ray (exact). A sampled light: ``spp`` stratified samples
    (:func:`stratified_samples`) of both the emitter and the BSDF, combined by the power heuristic
    (multiple importance sampling, as Mitsuba's path tracer does: light sampling alone turns the
    few sky directions a window lets through into fireflies). ``pixel_ids`` (N,) flat pixel indices
    pick each pixel's pattern. ``portals`` (rrf.scene.portals.Portal each): an environment emitter's
    light sample is a point on them instead of the whole sphere. ``penumbra_spp``: extra samples of a
    polygonal area light where its first ``spp`` disagree (:func:`_sampled_light`).
    ``environment_spp``: the samples of an infinite emitter (environment, constant; None: ``spp``),
    ``spp`` those of an area light. One kernel evaluates all emitters."""
    mi = mitsuba_module()
    spp = max(1, int(spp))
    env_spp = spp if environment_spp is None else max(1, int(environment_spp))
    total = si.emitter(mi_scene).eval(si, True)
    for k, e in enumerate(mi_scene.emitters()):
        if mi.has_flag(e.flags(), mi.EmitterFlags.Delta):
            total += delta_light(mi, mi_scene, e, si)
        else:
            infinite = mi.has_flag(e.flags(), mi.EmitterFlags.Infinite)
            total += _sampled_light(mi, mi_scene, e, si, pixel_ids, (env_spp if infinite else spp, int(penumbra_spp)),
                                    k, portals if infinite else ())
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


def _sampled_light(mi, mi_scene, emitter, si, pixel_ids, spp: tuple, salt: int, portals: tuple = ()):
    """The mean of ``spp[0]`` samples per ray of one sampled emitter's reflected light
    (:func:`_one_sample`), sample after sample in one kernel (a symbolic loop, :func:`_sample_loop`):
    each sample reads the hits as they are (no copy of them per sample) and its pattern's entries of
    every pixel (pixel-major, :func:`_patterns`). A polygonal area emitter (rrf.scene.polygon_lights) gets the ratio estimator
    on purely diffuse hits (:func:`_ratio_estimate`), which leaves noise in penumbrae only; there,
    where the first samples saw the light in part, ``spp[1]`` more shadow samples are taken (a second
    pattern of the pixel's own, so a pixel's value still depends on the pixel alone). In a scene whose
    every BSDF is diffuse the samples skip the BSDF (:func:`_light_sample`): the ratio needs it once."""
    import drjit as dr

    count, penumbra = spp
    ue, ub, lobe = _patterns(mi, pixel_ids, count, salt)
    row = dr.arange(mi.UInt32, len(pixel_ids)) * count
    bsdf = si.bsdf()
    both = si.is_valid()
    polys = None
    strategies = True  # the BSDF's sample beside the emitter's: at every hit of an environment seen whole
    if portals or not mi.has_flag(emitter.flags(), mi.EmitterFlags.Infinite):
        both &= mi.has_flag(bsdf.flags(), mi.BSDFFlags.Glossy)  # at glossy hits only of an area light or portals
        strategies = _has_glossy(mi, mi_scene)
    if not mi.has_flag(emitter.flags(), mi.EmitterFlags.Infinite):
        polys = polygons_of(mi, emitter)
    width = len(pixel_ids)
    if polys is not None and _all_diffuse(mi, mi_scene):  # every hit takes the ratio: no BSDF per sample
        def diffuse(j, seen, lit):
            weight, visible = _light_sample(mi, mi_scene, emitter, si, dr.gather(mi.Point2f, ue, row + j), si.is_valid())
            return seen + weight, lit + dr.select(visible, weight, 0.0)

        seen, lit = _sample_loop(mi, count, diffuse, (mi.Float, mi.Float), width)
        on = si.is_valid() & (seen > 0)  # elsewhere no sample saw the light's front: 0, as the plain mean is
        if penumbra > 0:
            seen, lit = _penumbra_samples(mi, mi_scene, emitter, si, pixel_ids, penumbra, salt, on, seen, lit, None)
        return _ratio_estimate(mi, polys, si, bsdf, on, mi.Color3f(0.0), seen, lit)
    if portals:
        portal_tables(mi, emitter, portals)  # built (once, on the host) before the loop is traced

    def general(j, total, seen, lit):
        at = row + j
        value, weight, visible = _one_sample(mi, mi_scene, emitter, si, bsdf, both, dr.gather(mi.Point2f, ue, at),
                                             dr.gather(mi.Point2f, ub, at), dr.gather(mi.Float, lobe, at), portals,
                                             strategies)
        return total + value, seen + weight, lit + dr.select(visible, weight, 0.0)

    total, seen, lit = _sample_loop(mi, count, general, (mi.Color3f, mi.Float, mi.Float), width)
    plain = total / count
    if polys is None:
        return plain
    on = _ratio_lanes(mi, si, bsdf, both, seen)
    if penumbra > 0:
        seen, lit = _penumbra_samples(mi, mi_scene, emitter, si, pixel_ids, penumbra, salt, on, seen, lit, plain)
    return _ratio_estimate(mi, polys, si, bsdf, on, plain, seen, lit)


def _penumbra_samples(mi, mi_scene, emitter, si, pixel_ids, penumbra: int, salt: int, on, seen, lit, plain):
    """``seen`` and ``lit`` with ``penumbra`` more light samples added on the lanes ``on`` whose first
    samples saw the light in part (0 < lit < seen), from a second pattern of each pixel's own
    (:data:`_PENUMBRA_SALT`). Those lanes are compacted first (a masked lane costs most of a sample):
    their position, normals and arriving side are all a light sample needs (:func:`_light_sample`).
    ``plain`` is evaluated with the first samples' sums, so those samples run once."""
    import drjit as dr

    more = on & (lit > 0) & (lit < seen)
    side = dr.select(mi.Frame3f.cos_theta(si.wi) >= 0, 1.0, -1.0)
    facing = mi.Vector3f(si.sh_frame.n * side)
    dr.eval(*([] if plain is None else [plain]), seen, lit, more, facing)
    idx = dr.compress(more)
    if dr.width(idx) == 0:
        return seen, lit
    sub = dr.zeros(mi.SurfaceInteraction3f, dr.width(idx))
    sub.p, sub.n = dr.gather(mi.Point3f, si.p, idx), dr.gather(mi.Normal3f, si.n, idx)
    sub.sh_frame = mi.Frame3f(dr.gather(mi.Vector3f, facing, idx))
    sub.wi, sub.time = mi.Vector3f(0.0, 0.0, 1.0), dr.gather(mi.Float, si.time, idx)
    ue = _patterns(mi, pixel_ids, penumbra, salt + _PENUMBRA_SALT)[0]

    def extra(j, seen, lit):
        weight, visible = _light_sample(mi, mi_scene, emitter, sub, dr.gather(mi.Point2f, ue, idx * penumbra + j),
                                        mi.Bool(True))
        return seen + weight, lit + dr.select(visible, weight, 0.0)

    extra_seen, extra_lit = _sample_loop(mi, penumbra, extra, (mi.Float, mi.Float), dr.width(idx))
    seen, lit = mi.Float(seen), mi.Float(lit)
    dr.scatter_reduce(dr.ReduceOp.Add, seen, extra_seen, idx)
    dr.scatter_reduce(dr.ReduceOp.Add, lit, extra_lit, idx)
    return seen, lit


_PENUMBRA_SALT = 1 << 20  # the penumbra's second pattern: salts no emitter index reaches


def _sample_loop(mi, count: int, step, types: tuple, width: int) -> tuple:
    """Sums over samples ``j = 0 .. count - 1`` of ``step(j, *sums)`` (which returns the sums with
    sample ``j`` added), as one symbolic Dr.Jit loop: its body is traced once, not once per sample
    (tracing a light sample costs about as much host time as the kernel's work on a frame). ``types``:
    the sums' Dr.Jit types, zero-initialised at ``width`` lanes; ``j`` is a UInt32 of those lanes."""
    import drjit as dr

    def body(j, *sums):
        return (j + 1, *step(j, *sums))

    state = (dr.zeros(mi.UInt32, width), *(dr.zeros(t, width) for t in types))
    return tuple(dr.while_loop(state, lambda j, *sums: j < count, body, label="light samples")[1:])


def has_polygon_lights(mi_scene) -> bool:
    """Whether any emitter of the scene gets the ratio estimator (rrf.scene.polygon_lights)."""
    mi = mitsuba_module()
    return any(polygons_of(mi, e) is not None for e in mi_scene.emitters())


_LOBES: dict = {}  # id(mi_scene) -> (the scene, every BSDF diffuse alone, some BSDF glossy): BSDFs never change


def _scene_lobes(mi, mi_scene) -> tuple[bool, bool]:
    """(every shape's BSDF is diffuse reflection alone, some shape's BSDF has a glossy lobe), read
    once per scene: a frame does not walk its shapes again."""
    hit = _LOBES.get(id(mi_scene))
    if hit is None or hit[0] is not mi_scene:
        flags = [int(s.bsdf().flags()) if s.bsdf() is not None else 0 for s in mi_scene.shapes()]
        lobes, diffuse, glossy = int(mi.BSDFFlags.All), int(mi.BSDFFlags.DiffuseReflection), int(mi.BSDFFlags.Glossy)
        if len(_LOBES) > 8:
            _LOBES.clear()
        hit = _LOBES[id(mi_scene)] = (mi_scene, bool(flags) and all(f & lobes == diffuse for f in flags),
                                      any(f & glossy for f in flags))
    return hit[1], hit[2]


def _all_diffuse(mi, mi_scene) -> bool:
    """Whether every shape's BSDF is diffuse reflection alone (the ratio estimator serves every hit)."""
    return _scene_lobes(mi, mi_scene)[0]


def _has_glossy(mi, mi_scene) -> bool:
    """Whether any shape of the scene has a glossy BSDF lobe (else an area light's BSDF sample,
    taken at glossy hits only, is left out of the kernel)."""
    return _scene_lobes(mi, mi_scene)[1]


def _ratio_lanes(mi, si, bsdf, both, seen):
    """Hits whose BSDF is diffuse reflection alone (no glossy sample to weigh) and where some light
    sample saw the emitter's front: the ratio estimator's lanes."""
    lobes = bsdf.flags() & mi.UInt32(int(mi.BSDFFlags.All))
    return si.is_valid() & ~both & (lobes == mi.UInt32(int(mi.BSDFFlags.DiffuseReflection))) & (seen > 0)


def _light_sample(mi, mi_scene, emitter, s, ue, active):
    """One light sample per ray: its unshadowed geometric weight (:func:`_ratio_weight`) and whether
    its shadow ray is clear. No BSDF is evaluated: on the ratio's lanes it is Lambertian."""
    ds, weight = emitter.sample_direction(s, ue, active)
    on = active & (ds.pdf > 0)
    return _ratio_weight(mi, s, ds, weight, on), on & ~mi_scene.ray_test(s.spawn_ray_to(ds.p), on)


def _ratio_weight(mi, s, ds, weight, on):
    """A light sample's unshadowed weight for the ratio estimator, up to a constant of the hit:
    |cos| at the hit (the side the ray arrived from) times the channels' sum of emitted / pdf."""
    import drjit as dr

    cosine = dr.abs(dr.dot(s.sh_frame.n, ds.d)) * (dr.dot(s.sh_frame.n, ds.d) * mi.Frame3f.cos_theta(s.wi) > 0)
    return dr.select(on, cosine * (weight[0] + weight[1] + weight[2]), 0.0)


def _ratio_estimate(mi, polys, si, bsdf, on, plain, seen, lit):
    """``f * L * C(x) * lit / seen`` on the lanes ``on`` (:func:`_ratio_lanes`; rrf.scene.polygon_lights:
    C in closed form, ``lit / seen`` the samples' visible share of their unshadowed weight), ``plain``
    elsewhere. The hemisphere is the side the ray arrived from (a two-sided BSDF lights both)."""
    import drjit as dr

    side = dr.select(mi.Frame3f.cos_theta(si.wi) >= 0, 1.0, -1.0)
    cosine = cosine_integral(mi, polys, si.p, si.sh_frame.n * side)
    f = bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(0.0, 0.0, side), on)  # f * cos(0): the diffuse BSDF
    radiance = mi.Color3f(*map(float, polys.radiance))
    return dr.select(on, f * radiance * cosine * lit / dr.maximum(seen, 1e-30), plain)


def _one_sample(mi, mi_scene, emitter, s, bsdf, both, ue, ub, lobe, portals=(), strategies: bool = True):
    """One sample per ray of one sampled emitter's reflected light, with its light sample's unshadowed
    weight (:func:`_ratio_weight`; 0 through portals) and visibility. An environment or constant
    emitter seen whole: an emitter sample and a BSDF sample, weighted by the power heuristic. An area
    emitter, or an environment through ``portals`` (a point on them, rrf.scene.portal_sampling.portal_sample;
    they cover every opening, rrf.scene.portal_coverage): the same at glossy hits (``both``), the
    emitter's sample alone at the others (for a diffuse surface it is already the better strategy,
    and it saves the BSDF sample's ray)."""
    import drjit as dr

    ctx = mi.BSDFContext()
    active = s.is_valid()
    # the emitter's sample
    if portals:
        value, pdf_e, pdf_b = portal_sample(mi, mi_scene, emitter, s, bsdf, portals, ue, active)
        light = dr.select(pdf_e > 0, value * dr.select(both, _power(pdf_e, pdf_b), 1.0), 0.0)
        unshadowed, visible = mi.Float(0.0), mi.Bool(False)
    else:
        ds, weight = emitter.sample_direction(s, ue, active)
        on = active & (ds.pdf > 0)
        f, pdf_b = bsdf.eval_pdf(ctx, s, s.to_local(ds.d), on)
        unshadowed = _ratio_weight(mi, s, ds, weight, on)
        visible = on & ~mi_scene.ray_test(s.spawn_ray_to(ds.p), on)
        light = dr.select(visible, f * weight * dr.select(both, _power(ds.pdf, pdf_b), 1.0), 0.0)
    if not strategies:  # no glossy hit anywhere: the emitter's sample alone
        return light, unshadowed, visible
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
    return light + dr.select(on, bw * emitter.eval(hit, on) * mis, 0.0), unshadowed, visible
