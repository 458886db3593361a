"""Movable objects and their poses as RRF inputs.

A scene config may declare movable objects (``scene.movable``: per object id a translation box, the
min/max corner of the world-space offset, and an angle range in degrees about the object's vertical
axis through its rest pivot, the centre of its rest bounding box; ``scene.movable_builtin=true`` adds
a built-in scene's own declaration, ``SceneDefaults.movable_ranges``). Only a scene with a
declaration gets pose attributes: ``pose_<id>`` (4 columns: the offset and the angle, each mapped from
its declared range to [-1, 1]; a zero-width axis gives 0).

Surface points of a declared object enter the model in its rest frame (position and normal mapped
back through the inverse of its current pose, :func:`localize`): the object's own points stay in the
kd-tree leaves around its rest box whatever its pose, while every other point stays in world space.
The pose of a frame is read from the scene (:func:`pose_of`), so the G-buffer and the pose columns
always describe the same state.

A spot light is declared movable the same way, by its emitter id (rrf.scene.spot_lights): the same
range and pose columns, the pivot its rest position (the angle turns its aim about the vertical);
it has no pixels to localize.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from rrf.scene.extent import length_unit
from rrf.scene.load import LoadedScene
from rrf.scene.motion import rigid_about
from rrf.scene.row_products import matmul

PREFIX = "pose_"
WIDTH = 4
# Zero-width and range tests: TOL degrees, and TOL world units times the largest |coordinate| of the declared
# offset box, at least 1 (so 1e-6 in the built-in rooms, whose offsets stay below 1; relative in a scene in mm).
TOL = 1e-6


@dataclass(frozen=True)
class MovableRange:
    """Declared range of one movable object: offset box (2, 3), angle range (2,) degrees, rest pivot
    (3,); ``light``: the id is a spot emitter's (rrf.scene.spot_lights), not an object's."""

    object_id: str
    translation: np.ndarray
    angle: np.ndarray
    pivot: np.ndarray
    light: bool = False

    @property
    def attribute(self) -> str:
        return PREFIX + self.object_id

    @property
    def length_tol(self) -> float:
        """World units below which an offset axis is zero-width or a pose counts as in range."""
        return TOL * max(1.0, float(np.max(np.abs(self.translation))))

    def normalized(self, translation, angle: float) -> np.ndarray:
        """(4,) the pose mapped from the declared range to [-1, 1] (0 on a zero-width axis)."""
        lo = np.concatenate([self.translation[0], self.angle[:1]])
        hi = np.concatenate([self.translation[1], self.angle[1:]])
        v = np.concatenate([np.asarray(translation, np.float64).reshape(3), [float(angle)]])
        half = 0.5 * (hi - lo)
        tol = np.array([self.length_tol] * 3 + [TOL])
        return np.where(half > tol, (v - 0.5 * (lo + hi)) / np.maximum(half, tol), 0.0).astype(np.float32)

    def check(self, translation, angle: float) -> None:
        """ValueError (one line) for a pose outside the declared range."""
        t = np.asarray(translation, np.float64).reshape(3)
        a = float(angle)
        eps = self.length_tol
        if (t < self.translation[0] - eps).any() or (t > self.translation[1] + eps).any() or \
                not (self.angle[0] - 1e-4 <= a <= self.angle[1] + 1e-4):
            raise ValueError(
                f"pose of {self.object_id} (translation {np.round(t, 6).tolist()}, angle {a:.6g} deg) is outside its "
                f"declared range (translation {self.translation.tolist()}, angle {self.angle.tolist()})")

    def sample(self, rng: np.random.Generator) -> tuple[np.ndarray, float]:
        u = rng.random(4)
        t = self.translation[0] + u[:3] * (self.translation[1] - self.translation[0])
        return t, float(self.angle[0] + u[3] * (self.angle[1] - self.angle[0]))

    def transform(self, translation, angle: float) -> np.ndarray:
        return rigid_about(self.pivot, translation, angle)


def _range_of(oid: str, decl: Mapping) -> tuple[np.ndarray, np.ndarray]:
    tr = decl.get("translation") if decl.get("translation") is not None else [[0.0] * 3, [0.0] * 3]
    ang = decl.get("angle") if decl.get("angle") is not None else [0.0, 0.0]
    try:
        t = np.asarray([[float(v) for v in c] for c in tr], np.float64)
        a = np.asarray([float(v) for v in ang], np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"scene.movable {oid}: translation must be [[x0,y0,z0],[x1,y1,z1]] and angle [a0,a1]") from None
    if t.shape != (2, 3) or a.shape != (2,) or not (np.isfinite(t).all() and np.isfinite(a).all()):
        raise ValueError(f"scene.movable {oid}: translation must be [[x0,y0,z0],[x1,y1,z1]] and angle [a0,a1] (finite)")
    if (t[1] < t[0]).any() or a[1] < a[0]:
        raise ValueError(f"scene.movable {oid}: empty range (a max corner below its min): translation {t.tolist()}, angle {a.tolist()}")
    if (t[1] - t[0]).max() <= TOL and a[1] - a[0] <= TOL:
        raise ValueError(f"scene.movable {oid}: empty range (nothing moves): translation {t.tolist()}, angle {a.tolist()}")
    return t, a


def declarations(scfg, scene: LoadedScene) -> list[dict]:
    """The movable declarations of a scene config section (dict or DictConfig): the scene's own
    (``SceneDefaults.movable_ranges``; none for XML scenes) when ``movable_builtin`` is set, then
    ``movable`` (which replaces a built-in one of the same id). Plain dicts ``{object, translation, angle}``."""
    get = (lambda k, d=None: scfg.get(k, d))
    out = {}
    if bool(get("movable_builtin", False)):
        d = scene.defaults
        for oid, r in (getattr(d, "movable_ranges", None) or {}).items():
            out[oid] = {"object": oid, **r}
    for m in get("movable") or []:
        m = dict(m)
        out[str(m.get("object"))] = {"object": str(m.get("object")), "translation": m.get("translation"),
                                     "angle": m.get("angle")}
    return list(out.values())


def declare_from_config(scene: LoadedScene, scfg) -> LoadedScene:
    """:func:`declare` with the declarations of a scene config section."""
    return declare(scene, declarations(scfg, scene))


def declare(scene: LoadedScene, decls: Sequence[Mapping]) -> LoadedScene:
    """Validate the declarations against the scene (at rest) and record them as ``scene.movable``
    (object id -> MovableRange). One-line ValueError for an unknown object id or an empty range."""
    scene.movable = {}
    for decl in decls:
        oid = str(decl.get("object"))
        if oid in scene.movable:
            raise ValueError(f"scene.movable: object {oid!r} is declared twice")
        if scene.is_spot(oid):
            t, a = _range_of(oid, decl)
            if not np.array_equal(scene.transform_of(oid), np.eye(4)):
                raise ValueError(f"scene.movable: spot light {oid!r} must be at rest when declared")
            scene.movable[oid] = MovableRange(oid, t, a, scene.spots[oid].position, light=True)
            continue
        if oid not in scene.object_ids and oid not in (scene._handles or {}):
            raise ValueError(_not_movable(scene, oid))
        t, a = _range_of(oid, decl)
        handle = scene.handle_of(oid)
        if handle not in scene._rest:
            raise ValueError(f"scene.movable: object {oid!r} has no transform or vertices to move")
        if not np.allclose(scene.poses[scene._handles[handle][0]], np.eye(4)):
            raise ValueError(f"scene.movable: object {oid!r} must be at rest when declared")
        bb = scene.object_bbox(oid)
        scene.movable[oid] = MovableRange(oid, t, a, 0.5 * (bb[0] + bb[1]))
    return scene


def _not_movable(scene: LoadedScene, oid: str) -> str:
    """The one-line refusal of a declared id that is neither an object nor a spot light."""
    kind = next((lt.kind for lt in scene.lights if lt.name == oid and lt.kind != "area"), None)
    hint = " (a point light moves by scene.light_box)" if kind == "point" else ""
    what = f"{oid!r} is a {kind} light, not a shape or a spot light{hint}" if kind else f"has no object {oid!r} and no spot light"
    spots = ", ".join(scene.spots or {}) or "none"
    return f"scene.movable: scene {scene.name} {what} (objects: {', '.join(scene.object_ids)}; spot lights: {spots})"


def movable(scene: LoadedScene) -> dict:
    return getattr(scene, "movable", None) or {}


def attribute_names(scene: LoadedScene) -> list[str]:
    return [r.attribute for r in movable(scene).values()]


def key(scene: LoadedScene) -> list | None:
    """The declared ranges for cache keys (None for a static scene, so its keys do not change)."""
    m = movable(scene)
    if not m:
        return None
    return [[r.object_id, r.translation.tolist(), r.angle.tolist()] for r in m.values()]


def pose_of(scene: LoadedScene, r: MovableRange, poses: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """(translation (3,), angle degrees) of the object's current pose (``poses`` (K, 4, 4): every
    object's, instead of the scene's own; a rotation about the vertical axis through its pivot, then
    an offset; a spot light's is the scene's, whatever ``poses``); ValueError if the pose is not of that form."""
    if r.light:
        M = scene.transform_of(r.object_id)
    else:
        M = (scene.poses if poses is None else poses)[scene._handles[scene.handle_of(r.object_id)][0]]
    R = M[:3, :3]
    a = float(np.degrees(np.arctan2(R[0, 2], R[0, 0])))
    if not np.allclose(R, rigid_about(np.zeros(3), np.zeros(3), a)[:3, :3], atol=1e-6):
        raise ValueError(f"pose of {r.object_id} is not a rotation about the vertical axis")
    t = M[:3, 3] - r.pivot + R @ r.pivot
    return t, a


def pose_columns(scene: LoadedScene, names: Sequence[str], poses: np.ndarray | None = None) -> dict:
    """{pose attribute: (4,) normalized pose} of the scene's current poses (or ``poses``, :func:`pose_of`),
    for the attributes ``names`` a model uses; ValueError (one line) for a pose outside its declared
    range or a pose attribute the scene does not declare."""
    m = {r.attribute: r for r in movable(scene).values()}
    out = {}
    for name in names:
        if not name.startswith(PREFIX):
            continue
        if name not in m:
            raise ValueError(f"the model takes {name} but the scene declares no movable object {name[len(PREFIX):]!r}")
        r = m[name]
        t, a = pose_of(scene, r, poses)
        r.check(t, a)
        out[name] = r.normalized(t, a)
    return out


def set_poses(scene: LoadedScene, poses: Mapping) -> None:
    """Move declared objects to ``poses`` {object id: (translation (3,), angle degrees)} after checking
    them against their ranges (one-line ValueError; nothing moves then)."""
    m = movable(scene)
    for oid, (t, a) in poses.items():
        if oid not in m:
            raise ValueError(f"pose for {oid!r}: not a declared movable object (declared: {', '.join(m) or 'none'})")
        m[oid].check(t, a)
    for oid, (t, a) in poses.items():
        scene.set_pose(oid, m[oid].transform(t, a))


def view_rng(view, unit: float = 1.0) -> np.random.Generator:
    """The pose stream of one training view: a function of its light and camera, so both traces of a
    view (target and its second estimate) see the same pose. With a scene unit other than 1
    (rrf.scene.extent.length_unit: a user's scene) they are hashed in scene units rounded to 1e-9, so
    the same room at any scale draws the same poses; a built-in room hashes its world units as they are."""
    v = np.concatenate([np.asarray(view.light, np.float64).ravel(), np.asarray(view.camera.origin, np.float64).ravel(),
                        np.asarray(view.camera.target, np.float64).ravel()])
    if unit != 1.0:
        v = np.round(v / unit, 9) + 0.0  # + 0.0: -0.0 and 0.0 hash alike
    h = hashlib.sha256(v.tobytes()).digest()
    return np.random.default_rng(np.frombuffer(h, np.uint32))


def apply_view_pose(scene: LoadedScene, view) -> dict:
    """Sample the view's pose of every declared object (uniform in its range), move the objects there;
    returns {pose attribute: (4,) normalized}, {} for a static scene. Undo with :func:`rest`."""
    m = movable(scene)
    if not m:
        return {}
    rng = view_rng(view, length_unit(scene))
    out = {}
    for r in m.values():
        t, a = r.sample(rng)
        scene.set_pose(r.object_id, r.transform(t, a))
        out[r.attribute] = r.normalized(t, a)
    return out


def rest(scene: LoadedScene) -> None:
    for r in movable(scene).values():
        scene.set_pose(r.object_id, np.eye(4))


_REST = np.eye(4)


def localize(scene: LoadedScene, g, poses: np.ndarray | None = None):
    """The G-buffer with the position and normal of every declared object's pixels in its rest frame
    (other pixels unchanged); the same G-buffer for a static scene. ``poses`` (K, 4, 4): every
    object's pose, instead of the scene's own."""
    m = movable(scene)
    if not m:
        return g
    pos, nrm = g.position.copy(), g.normal.copy()
    P, Nn, oid = pos.reshape(-1, 3), nrm.reshape(-1, 3), np.asarray(g.object_id).reshape(-1)
    for r in m.values():
        if r.light:  # a spot light has no pixels
            continue
        ks = scene._handles[scene.handle_of(r.object_id)]
        M = (scene.poses if poses is None else poses)[ks[0]]
        if np.array_equal(M, _REST):  # exactly at rest (as apply_state leaves it): nothing to undo
            continue
        rows = np.flatnonzero(oid == ks[0]) if len(ks) == 1 else np.flatnonzero(np.isin(oid, ks))  # integer rows: cheaper than a mask
        R = M[:3, :3]
        P[rows] = matmul(P[rows].astype(np.float64) - M[:3, 3], R).astype(np.float32)
        Nn[rows] = matmul(Nn[rows].astype(np.float64), R).astype(np.float32)
    return g._replace(position=pos, normal=nrm)


class PosedGBuffer:
    """A G-buffer in the model's frame (:func:`localize`) with each pose attribute as an (H, W, 4)
    constant image, read like a GBuffer by the renderer's matrix builders."""

    def __init__(self, g, cols: Mapping):
        self._g, self._cols = g, dict(cols)

    def constant_column(self, name):
        """The (WIDTH,) value of pose attribute ``name`` (the same in every pixel), None for any other name."""
        return self._cols.get(name)

    def __getattr__(self, name):
        cols = self.__dict__.get("_cols", {})
        if name in cols:
            return np.broadcast_to(cols[name], (*self._g.shape, WIDTH))
        return getattr(self._g, name)


def model_inputs(scene: LoadedScene, g, pose_cols: Mapping, poses: np.ndarray | None = None):
    """What the renderer builds X from: ``g`` itself for a static scene, else the localized G-buffer
    (:func:`localize` with ``poses``) with the pose columns."""
    if not movable(scene):
        return g
    return PosedGBuffer(localize(scene, g, poses), pose_cols)


def check_motion(scene: LoadedScene, object_id, translations, angles) -> None:
    """ValueError (one line) when a linear motion of a declared object leaves its range (the range is
    convex, so its two ends decide); an undeclared object is not checked (a static model)."""
    m = movable(scene)
    if object_id is None or object_id not in m:
        return
    for t, a in zip(translations, angles):
        try:
            m[object_id].check(t, a)
        except ValueError as exc:
            raise ValueError(f"the main job's motion leaves the declared range: {exc}") from None


def describe(scene: LoadedScene) -> dict:
    return {r.object_id: {"translation": r.translation.tolist(), "angle": r.angle.tolist(), "pivot": r.pivot.tolist(),
                          **({"light": "spot"} if r.light else {})} for r in movable(scene).values()}
