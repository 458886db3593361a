"""Several point lights under one light box: one RRF for a unit point light, combined by linearity.

With a light box the model learns the indirect light of ONE point light of unit intensity (1, 1, 1)
W/sr moving inside that box. Indirect light is linear in the emitters, so a scene lit by point lights
i = 1..P at p_i with intensities I_i has indirect(x) = sum_i I_i * RRF(x, p_i), and each light's
direct light is exact (one shadow ray per pixel and light). A scene with several point emitters is
therefore loaded with its first point emitter as the *carrier* (the light ``LoadedScene.set_light``
moves, at unit intensity: the training data's one light) and every other point emitter switched off
(intensity 0); the lights themselves are kept as :class:`PointLightSpec` (their XML position and
colour) and a frame renders them as K virtual lights (:func:`light_set`). Those named in
``scene.movable_lights`` take positions given per frame; the others stay at their XML positions.

A movable light may have a box of its own (``scene.light_boxes`` {id: [[lo], [hi]]}, or the sidecar's
``light_boxes``): a frame keeps it inside that box. The one unit-light RRF is then trained over the
region that holds every light's box and every fixed light's position (:func:`training_region`: their
bounding box, or ``scene.light_box`` when given and holding them all), so every light a frame
evaluates lies where the model saw training lights.

Refused (one line): a named light that is not a point emitter of the scene, a point light outside the
light box (its indirect would be the RRF extrapolated), a box that does not hold its light's XML
position, a frame's light outside its own box, and any other emitter beside several point lights
(its indirect light would be counted once per point light).
"""
from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from rrf.scene.backend import mitsuba_module
from rrf.scene.lights import SceneLight
from rrf.scene.validation import SceneError, validate_box


@dataclass(frozen=True)
class PointLightSpec:
    """One point emitter of the file: its id, XML position (3,) world units, intensity (3,) W/sr RGB,
    whether a frame may move it (``scene.movable_lights``), its own box ((lo), (hi)) world units when
    it has one (``scene.light_boxes``; None: the shared light box, no per-frame check), its
    parameter prefix and Mitsuba sampling weight as the file gives them."""

    name: str
    position: tuple
    intensity: tuple
    movable: bool
    box: tuple | None = None
    key: str = ""
    sampling_weight: float = 1.0


def _point_emitters(mi_scene) -> list:
    return [e for e in mi_scene.emitters() if e.class_name() == "PointLight"]


def _emitter_params(params, emitter) -> str:
    """The scene-parameter prefix of ``emitter`` (the key before ``.position``)."""
    for key, (_, _, node, _) in params.properties.items():
        if key.endswith(".position") and node is not None and node == emitter:
            return key[: -len(".position")]
    raise SceneError(f"could not find the parameters of point light {emitter.id()!r} in the scene")


def xml_positions(mi, mi_scene) -> dict:
    """{id: XML position (3,) float64} of every point emitter of a scene as loaded."""
    params = mi.traverse(mi_scene)
    return {e.id() or f"point_{k}": np.array(params[_emitter_params(params, e) + ".position"], np.float64).ravel()
            for k, e in enumerate(_point_emitters(mi_scene))}


def _inside(p, box) -> bool:
    lo, hi = np.asarray(box, np.float64)
    return bool(np.all(np.asarray(p, np.float64) >= lo) and np.all(np.asarray(p, np.float64) <= hi))


def training_region(source: str, light_box, light_boxes: dict, positions: dict, movable) -> tuple[np.ndarray, dict]:
    """(the training lights' box (2, 3), {id: own box (2, 3)}) of a scene whose movable point lights
    have boxes of their own: ``light_boxes`` {id: [[lo], [hi]]} world units, ``positions`` the point
    emitters' XML positions (:func:`xml_positions`), ``movable`` the other movable ids (they move in
    ``light_box``). The region is ``light_box`` when given (it must hold every box and every fixed
    light), else the bounding box of the boxes and the fixed lights' positions. SceneError (one line)
    for an id that is not a point emitter, a malformed box, a box without its light's XML position, a
    movable light without a box, or a light box that does not hold them."""
    unknown = [n for n in light_boxes if n not in positions]
    if unknown:
        raise SceneError(f"{source}: scene.light_boxes names {unknown}, not point emitters of the scene "
                         f"(point emitters: {list(positions)})")
    boxes = {n: validate_box(f"scene.light_boxes.{n}", b) for n, b in light_boxes.items()}
    for n, b in boxes.items():
        if not _inside(positions[n], b):
            raise SceneError(f"{source}: scene.light_boxes.{n} {b.tolist()} does not hold light {n!r}'s XML position "
                             f"{positions[n].tolist()}")
    shared = [n for n in movable if n not in boxes]
    if shared and light_box is None:
        raise SceneError(f"{source}: movable light(s) {shared} have no box: give scene.light_boxes.<id> or scene.light_box")
    fixed = [positions[n] for n in positions if n not in boxes and n not in movable]
    corners = [c for b in boxes.values() for c in b] + fixed
    if light_box is None:
        return np.array([np.min(corners, 0), np.max(corners, 0)]), boxes
    lb = validate_box("scene.light_box", light_box)
    outside = [n for n, b in boxes.items() if not (_inside(b[0], lb) and _inside(b[1], lb))]
    if outside:
        raise SceneError(f"{source}: scene.light_boxes of {outside} leave scene.light_box {lb.tolist()} (the box the "
                         f"RRF is trained in); give no scene.light_box to train over all of them")
    return lb, boxes


def several_points(mi_scene, source: str, movable_lights) -> tuple | None:
    """The lights of a scene with a light box and several point emitters: (SceneLight per emitter,
    the named movable ones marked), or None for a scene with at most one point emitter (the one
    movable point light, rrf.scene.lights.with_movable_point). SceneError (one line) as the module
    says."""
    points = _point_emitters(mi_scene)
    names = [e.id() or f"point_{k}" for k, e in enumerate(points)]
    wanted = list(movable_lights or [])
    unknown = [n for n in wanted if n not in names]
    if unknown:
        raise SceneError(f"{source}: scene.movable_lights names {unknown}, not point emitters of the scene "
                         f"(point emitters: {names})")
    if len(points) <= 1:
        return None
    others = sorted({e.class_name() for e in mi_scene.emitters() if e.class_name() != "PointLight"})
    if others:
        raise SceneError(f"{source}: {len(points)} point lights under scene.light_box beside fixed {others}: their "
                         f"indirect light would be counted once per point light; refused (without scene.light_box "
                         f"all lights render fixed)")
    return tuple(SceneLight("point", n, None, n in wanted) for n in names)


def switch_to_carrier(mi, params, mi_scene, lights: tuple, light_box, source: str,
                      light_boxes: dict | None = None) -> tuple[str, tuple]:
    """Refuse a point light outside ``light_box`` (2, 3); set the first point emitter to unit intensity and every other point emitter to 0 (the training
    data's one unit light, :mod:`rrf.scene.point_lights`); returns (the carrier's parameter prefix,
    the PointLightSpec of every point emitter, read before the change; ``light_boxes`` {id: (2, 3)}
    the movable lights' own boxes)."""
    specs, keys = [], []
    for lt, e in zip(lights, _point_emitters(mi_scene)):
        key = _emitter_params(params, e)
        keys.append(key)
        box = (light_boxes or {}).get(lt.name)
        weight = float(params[key + ".sampling_weight"]) if key + ".sampling_weight" in params.keys() else 1.0
        specs.append(PointLightSpec(lt.name, tuple(np.array(params[key + ".position"], np.float64).ravel().tolist()),
                                    tuple(np.resize(np.array(params[key + ".intensity.value"], np.float64).ravel(), 3).tolist()),
                                    lt.movable, None if box is None else tuple(map(tuple, np.asarray(box, np.float64).tolist())),
                                    key, weight))
    lo, hi = np.asarray(light_box, np.float64)
    for s in specs:
        if not (np.all(np.asarray(s.position) >= lo) and np.all(np.asarray(s.position) <= hi)):
            raise SceneError(f"{source}: point light {s.name!r} at {list(s.position)} lies outside scene.light_box "
                             f"{[lo.tolist(), hi.tolist()]} (its indirect light comes from the RRF trained in that box)")
    params[keys[0] + ".intensity.value"] = mi.Color3f(1.0, 1.0, 1.0)
    for key in keys[1:]:  # off, and never picked by Mitsuba's emitter sampling (no samples wasted on it)
        params[key + ".intensity.value"] = mi.Color3f(0.0, 0.0, 0.0)
        if key + ".sampling_weight" in params.keys():
            params[key + ".sampling_weight"] = 0.0
    params.update()
    return keys[0], tuple(specs)


def carrier_direct(mi_scene, si):
    """Direct light (Dr.Jit Color3f, unevaluated) of the carrier alone at hits ``si``: its BSDF *
    cosine * radiance over one shadow ray (the scene's sampling would pick among all point emitters)."""
    from rrf.scene.lights import delta_light

    return delta_light(mitsuba_module(), mi_scene, _point_emitters(mi_scene)[0], si)


def light_set(specs: tuple, positions=None, source: str = "scene") -> tuple[np.ndarray, np.ndarray]:
    """(L (P, 3) positions, C (P, 3) colours) of a frame of a several-point-lights scene, the renderer's
    virtual lights relative to the unit carrier: every point light at its XML position and intensity,
    the movable ones (``specs`` order) at ``positions`` (M, 3) when given (None: their XML positions).
    ValueError (one line) when the count is not the scene's movable point lights'."""
    L = np.array([s.position for s in specs], np.float64).reshape(-1, 3)
    C = np.array([s.intensity for s in specs], np.float64).reshape(-1, 3)
    movable = [k for k, s in enumerate(specs) if s.movable]
    if positions is not None:
        P = np.asarray(positions, np.float64).reshape(-1, 3)
        if len(P) != len(movable):
            names = [specs[k].name for k in movable]
            raise ValueError(f"{source} has {len(movable)} movable point light(s) {names} (scene.movable_lights): "
                             f"give that many positions, got {len(P)}")
        if not np.isfinite(P).all():
            raise ValueError(f"light positions must be finite, got {P.tolist()}")
        for k, p in zip(movable, P):
            if specs[k].box is not None and not _inside(p, specs[k].box):
                raise ValueError(f"light {specs[k].name!r} at {p.tolist()} leaves its box {[list(c) for c in specs[k].box]} "
                                 f"(scene.light_boxes)")
        L[movable] = P
    return L, C


def movable_boxes(scene) -> dict:
    """{id: (2, 3) box} of a several-point-lights scene's movable lights: each one's own box, or the
    scene's light box for one without (empty for other scenes)."""
    return {s.name: np.asarray(s.box if s.box is not None else scene.light_box, np.float64)
            for s in getattr(scene, "point_lights", ()) if s.movable}


@contextmanager
def lights_on(scene, L: np.ndarray, C: np.ndarray):
    """Every point emitter of a several-point-lights ``scene`` on for the block, light k at ``L[k]``
    with intensity ``C[k]`` W/sr (:func:`light_set`'s pair; the carrier's unit times its colour) and
    its file's sampling weight, so that Mitsuba's path tracer renders the scene as lit (a reference, a
    path-traced peer); then the carrier back at its unit light and position, the others off.
    ``scene.lights_on`` holds (L, C) meanwhile (the reference cache's key reads it)."""
    mi = mitsuba_module()
    params = mi.traverse(scene.mi_scene)
    specs = scene.point_lights

    vec = mi.variant().startswith("llvm")

    def put(key, pos, col, weight):
        p, c = mi.Point3f(*[float(v) for v in pos]), mi.Color3f(*[float(v) for v in col])
        if vec:  # opaque values: new positions and colours do not recompile the path tracer's kernels
            import drjit as dr

            dr.make_opaque(p, c)
        params[key + ".position"] = p
        params[key + ".intensity.value"] = c
        if key + ".sampling_weight" in params.keys():
            params[key + ".sampling_weight"] = float(weight)

    for s, pos, col in zip(specs, np.asarray(L, np.float64), np.asarray(C, np.float64)):
        put(s.key, pos, col, s.sampling_weight)
    params.update()
    scene.lights_on = (np.array(L, np.float64), np.array(C, np.float64))
    try:
        yield
    finally:
        scene.lights_on = None
        put(specs[0].key, scene.light_position, scene.light_intensity, specs[0].sampling_weight)
        for s in specs[1:]:
            put(s.key, s.position, (0.0, 0.0, 0.0), 0.0)
        params.update()


def frame_lights(scene, light) -> tuple[np.ndarray, np.ndarray | None]:
    """(L (K, 3), C (K, 3) or None) the renderer lights a state's ``light`` with: a several-point-lights
    scene's every light (:func:`light_set`, ``light`` (M, 3) its movable ones' positions), else the one
    light at ``light`` (3,) in the scene's own colour (None)."""
    if getattr(scene, "point_lights", ()):
        return light_set(scene.point_lights, np.asarray(light, np.float64).reshape(-1, 3), f"scene {scene.name}")
    return np.asarray(light, np.float64).reshape(1, 3), None


@contextmanager
def lit_for_mitsuba(scene, light):
    """The block sees ``scene`` lit at a state's ``light`` by Mitsuba's own emitters (a reference, the
    path tracer): a several-point-lights scene's every light on (:func:`lights_on`); any other scene
    as it is (its light already moved there)."""
    if not getattr(scene, "point_lights", ()):
        yield
        return
    with lights_on(scene, *frame_lights(scene, light)):
        yield
