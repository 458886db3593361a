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

Refused (one line): a named light that is not a point emitter of the scene, a point light outside the
light box (its indirect would be the RRF extrapolated), and any other emitter beside several point
lights (its indirect light would be counted once per point light).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rrf.scene.backend import mitsuba_module
from rrf.scene.lights import SceneLight
from rrf.scene.validation import SceneError


@dataclass(frozen=True)
class PointLightSpec:
    """One point emitter of the file: its id, XML position (3,) world units, intensity (3,) W/sr RGB,
    and whether a frame may move it (``scene.movable_lights``)."""

    name: str
    position: tuple
    intensity: tuple
    movable: bool


def _point_emitters(mi_scene) -> list:
    return [e for e in mi_scene.emitters() if e.class_name() == "PointLight"]


def _emitter_params(params, emitter) -> str:
    """The scene-parameter prefix of ``emitter`` (the key before ``.position``)."""
    for key, (_, _, node, _) in params.properties.items():
        if key.endswith(".position") and node is not None and node == emitter:
            return key[: -len(".position")]
    raise SceneError(f"could not find the parameters of point light {emitter.id()!r} in the scene")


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


def switch_to_carrier(mi, params, mi_scene, lights: tuple, light_box, source: str) -> tuple[str, tuple]:
    """Refuse a point light outside ``light_box`` (2, 3); set the first point emitter to unit intensity and every other point emitter to 0 (the training
    data's one unit light, :mod:`rrf.scene.point_lights`); returns (the carrier's parameter prefix,
    the PointLightSpec of every point emitter, read before the change)."""
    specs, keys = [], []
    for lt, e in zip(lights, _point_emitters(mi_scene)):
        key = _emitter_params(params, e)
        keys.append(key)
        specs.append(PointLightSpec(lt.name, tuple(np.array(params[key + ".position"], np.float64).ravel().tolist()),
                                    tuple(np.resize(np.array(params[key + ".intensity.value"], np.float64).ravel(), 3).tolist()),
                                    lt.movable))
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
        L[movable] = P
    return L, C


def refuse_several(scene, command: str) -> None:
    """SceneError (one line) when ``command`` would light ``scene`` wrongly: it moves one light, and a
    scene with several point lights under its light box would render only the light that carries the
    training data (``render_rrf`` renders all of them)."""
    specs = getattr(scene, "point_lights", ())
    if specs:
        names = ", ".join(lt.name for lt in specs)
        raise SceneError(f"scene {scene.name} has {len(specs)} point lights under its light box ({names}): "
                         f"{command} moves one light and is not built for several; render_rrf renders them")
