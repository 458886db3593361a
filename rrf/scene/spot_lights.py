"""Movable spot lights: a spot emitter moved by the same rigid pose as a movable object.

A spot light of an XML scene is declared movable by its emitter id in ``scene.movable``, with the
same range as an object's (rrf.scene.poses): an offset box (world units) and an angle range (degrees
about the vertical axis through the spot's rest position, which turns its aim; a spot aimed straight
down is unchanged by it). Its pose is the model's input (``pose_<id>``, four columns like an
object's); the light itself has no pixels, so nothing is localized and no flow follows it. The
direct light stays exact (one shadow ray per pixel) at the pose the scene holds, since the pose
is written into the emitter's ``to_world`` (the spot looks along its local +z).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rrf.scene.backend import mitsuba_module


class SpotRest(NamedTuple):
    """One spot emitter at rest: its ``to_world`` (4, 4) as loaded and its scene-parameter prefix."""

    to_world: np.ndarray
    key: str

    @property
    def position(self) -> np.ndarray:
        """(3,) world position of the spot at rest: the pivot its pose turns about."""
        return self.to_world[:3, 3].copy()


def spot_rests(mi_scene, params) -> dict:
    """{emitter id: SpotRest} of every spot emitter with an id whose ``to_world`` the scene
    parameters hold (an unnamed spot cannot be declared, so it is left out)."""
    ids = {e.id() for e in mi_scene.emitters() if e.class_name() == "SpotLight" and e.id()}
    return {i: SpotRest(np.array(params[f"{i}.to_world"].matrix, np.float64).reshape(4, 4), i)
            for i in sorted(ids) if f"{i}.to_world" in params.keys()}


def written_keys(rests: dict) -> list[str]:
    """The scene-parameter keys :func:`place` writes (kept when the parameters are reduced)."""
    return [f"{r.key}.to_world" for r in rests.values()]


def place(params, rest: SpotRest, transform) -> None:
    """Write the spot's ``to_world`` as ``transform`` (a rigid 4x4 world transform) times its rest
    one; the caller updates the parameters."""
    mi = mitsuba_module()
    M = np.asarray(transform, np.float64).reshape(4, 4) @ rest.to_world
    params[f"{rest.key}.to_world"] = mi.Transform4f(M.tolist()) if mi.variant().startswith("llvm") \
        else mi.ScalarTransform4f(M.tolist())


def move_spot(scene, spot_id: str, transform) -> None:
    """Move spot ``spot_id`` of a loaded scene (rrf.scene.load.LoadedScene) to the rigid world
    ``transform`` (4, 4) times its rest pose, and record it in ``scene.spot_poses``."""
    M = np.asarray(transform, np.float64).reshape(4, 4)
    if np.array_equal(M, scene.spot_poses[spot_id]):
        return  # already there: no scene update
    place(scene._params, scene.spots[spot_id], M)
    scene._params.update()
    scene.spot_poses[spot_id] = M

