"""Portals: the openings (windows, skylights) through which an environment light reaches a room.

A closed room lit by an ``envmap`` or ``constant`` emitter through a window sees the sky only in the
small solid angle of the opening; Mitsuba's emitter sampling spends almost all of its samples on
directions the walls block. A portal is a rectangle declared in world units by its four corners in
order around it (``scene.portals=[[[x,y,z],[x,y,z],[x,y,z],[x,y,z]], ...]``, or a ``"portals"`` list
of the same form in the scene's ``FILE.boxes.json``), placed in the opening, the way pbrt-v4 declares
an infinite light's portal. It is not geometry: no ray ever hits it, so the G-buffer, the training
targets and Mitsuba's reference are unchanged. Its normal is turned toward the camera box (the
room's inside). This module declares and checks portals; rrf.scene.portal_sampling samples the
environment's direct light through them.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass

import numpy as np

from rrf.scene.portal_coverage import check_coverage
from rrf.scene.validation import SceneError

#: How far from a right angle (cosine) and from a parallelogram (share of the edge length) four
#: corners may be and still count as a rectangle.
RECTANGLE_TOLERANCE = 1e-3
OPENING_RAYS = 4  # the opening check traces OPENING_RAYS^2 rays out through each portal


@dataclass(frozen=True)
class Portal:
    """One rectangle: ``corner`` (3,) and edges ``edge_u``, ``edge_v`` (3,) spanning it (world
    units), ``normal`` (3,) unit, pointing into the room."""

    corner: np.ndarray
    edge_u: np.ndarray
    edge_v: np.ndarray
    normal: np.ndarray

    @property
    def area(self) -> float:
        return float(np.linalg.norm(np.cross(self.edge_u, self.edge_v)))

    def describe(self) -> list:
        c = self.corner
        return [c.tolist(), (c + self.edge_u).tolist(), (c + self.edge_u + self.edge_v).tolist(), (c + self.edge_v).tolist()]


def sidecar_portals(path: str | None):
    """The ``"portals"`` list of XML scene ``path``'s ``FILE.boxes.json`` (unchecked), None where the
    file or the key is absent (a sidecar that is not JSON is refused by rrf.scene.load's reader)."""
    if not path:
        return None
    side = os.path.splitext(str(path))[0] + ".boxes.json"
    if not os.path.isfile(side):
        return None
    try:
        boxes = json.loads(open(side, encoding="utf-8").read())
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None
    return boxes.get("portals") if isinstance(boxes, dict) else None


def _rectangle(k: int, corners, source: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(corner, edge_u, edge_v) of declaration ``k``; SceneError (one line) unless it is four finite
    3D corners of a rectangle with positive area, given in order around it."""
    where = f"{source}: scene.portals[{k}]"
    try:
        p = np.asarray(corners, np.float64)
    except (TypeError, ValueError):
        p = np.zeros(0)
    if p.shape != (4, 3):
        raise SceneError(f"{where} must be four corners [[x,y,z],[x,y,z],[x,y,z],[x,y,z]] in order around the "
                         f"rectangle, got {corners!r}")
    if not np.isfinite(p).all():
        raise SceneError(f"{where} has non-finite corners {p.tolist()}")
    eu, ev = p[1] - p[0], p[3] - p[0]
    lu, lv = float(np.linalg.norm(eu)), float(np.linalg.norm(ev))
    size = max(lu, lv, float(np.abs(p).max()), 1e-30)
    if min(lu, lv) <= 1e-6 * size or np.linalg.norm(np.cross(eu, ev)) <= 1e-12 * size * size:
        raise SceneError(f"{where} has zero area (corners {p.tolist()}): it lets no light in")
    square = abs(float(np.dot(eu, ev))) / (lu * lv) <= RECTANGLE_TOLERANCE
    closed = np.linalg.norm(p[2] - (p[0] + eu + ev)) <= RECTANGLE_TOLERANCE * max(lu, lv)
    if not (square and closed):
        raise SceneError(f"{where} is not a rectangle (corners {p.tolist()}; give its four corners in order "
                         f"around it)")
    return p[0], eu, ev


def _inward(k: int, corner, normal, camera_box, target_box, source: str) -> np.ndarray:
    """``normal`` turned toward the room: the side of the camera box's and target box's centres;
    SceneError when they are on different sides of the portal's plane or on it."""
    side = [float(np.dot(np.asarray(b, np.float64).mean(0) - corner, normal)) for b in (camera_box, target_box)]
    scale = float(np.ptp(np.asarray(camera_box, np.float64), axis=0).max() + np.ptp(np.asarray(target_box, np.float64), axis=0).max())
    eps = 1e-6 * max(scale, float(np.abs(corner).max()), 1e-30)
    if side[0] * side[1] <= 0 or min(abs(s) for s in side) <= eps:
        raise SceneError(f"{source}: scene.portals[{k}] does not face the room: the camera box's and the target box's "
                         f"centres are not both on one side of its plane (a portal sits in an opening of the room's "
                         f"wall, the room on one side)")
    return normal if side[0] > 0 else -normal


def _opening_check(mi, mi_scene, k: int, portal: Portal, unit: float, source: str) -> None:
    """SceneError when every ray out of the room through a grid of points on the portal (along its
    normal, started just inside) hits geometry: the portal covers a wall, not an opening."""
    if not mi.variant().startswith("llvm"):
        return  # sampled lights need a vectorised variant; nothing to check against
    g = (np.arange(OPENING_RAYS) + 0.5) / OPENING_RAYS
    a, b = (x.ravel() for x in np.meshgrid(g, g))
    pts = portal.corner + a[:, None] * portal.edge_u + b[:, None] * portal.edge_v + 1e-4 * unit * portal.normal
    origin = mi.Point3f(*(mi.Float(np.ascontiguousarray(pts[:, c], np.float32)) for c in range(3)))
    ray = mi.Ray3f(origin, mi.Vector3f(*[float(-v) for v in portal.normal]))
    if bool(np.all(np.array(mi_scene.ray_test(ray), bool))):
        raise SceneError(f"{source}: scene.portals[{k}] opens onto no environment: every ray out through it hits "
                         f"geometry (corners {portal.describe()}; place it in the window's opening)")


def _plain(value):
    """Nested sequences (lists, tuples, OmegaConf lists) as nested lists; anything else as it is."""
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__iter__"):
        return value
    return [_plain(v) for v in value]


def declare_portals(scene, declared, path: str | None = None) -> tuple[Portal, ...]:
    """The portals of loaded scene ``scene`` (rrf.scene.load.LoadedScene): ``declared`` (a list of
    four-corner rectangles; None: those of ``path``'s sidecar, if any; []: none), checked
    (:func:`_rectangle`, facing the room, opening onto the environment, together covering every
    opening: rrf.scene.portal_coverage). SceneError (one line) for a bad declaration, or for portals
    in a scene without an environment (envmap, constant) emitter."""
    from rrf.scene.backend import mitsuba_module
    from rrf.scene.extent import length_unit

    if declared is None:
        declared = sidecar_portals(path)
    if not declared:
        return ()
    source = path or scene.name
    declared = _plain(declared)
    if not isinstance(declared, list):
        raise SceneError(f"{source}: scene.portals must be a list of rectangles [[[x,y,z] x 4], ...], got {declared!r}")
    if not any(lt.kind in ("envmap", "constant") for lt in scene.lights):
        raise SceneError(f"{source}: scene.portals needs an environment emitter (envmap or constant) for the portals "
                         f"to let in; the scene's emitters: {sorted({lt.kind for lt in scene.lights})}")
    mi = mitsuba_module()
    out = []
    for k, corners in enumerate(declared):
        corner, eu, ev = _rectangle(k, corners, source)
        n = np.cross(eu, ev)
        n = _inward(k, corner, n / np.linalg.norm(n), scene.camera_box, scene.target_box, source)
        portal = Portal(corner, eu, ev, n)
        _opening_check(mi, scene.mi_scene, k, portal, length_unit(scene), source)
        out.append(portal)
    if mi.variant().startswith("llvm"):
        check_coverage(mi, scene.mi_scene, out, scene.camera_box, length_unit(scene), source)
    return tuple(out)
