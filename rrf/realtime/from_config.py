"""Config sections to library objects: the Mitsuba backend, a scene, a camera, a light position and a
trained model, for the entry points (``experiments``) and the benchmarks (``bench``) alike.

A ``cfg`` is a composed command config (``experiments.config``); sections are read by key, so a plain
mapping with the same keys works too.
"""
from __future__ import annotations

import os

import numpy as np

from report.provenance import package_versions, resolved_config
from rrf.realtime import runs
from rrf.scene.backend import init_mitsuba
from rrf.scene.camera import make_camera
from rrf.scene.lights import with_movable_shapes
from rrf.scene.load import load_scene
from rrf.scene.sidecar import BOX_KEYS, read_boxes_sidecar
from rrf.scene.poses import declare_from_config


def init_backend(cfg):
    """Initialise Mitsuba with ``cfg.backend`` (variant, threads); returns the backend's info."""
    return init_mitsuba(str(cfg.backend.variant), cfg.backend.threads)


def complete_scene_section(scfg) -> None:
    """Fill an XML scene's unset boxes and fov range in place from ``FILE.boxes.json`` beside it
    (``rrf.scene.sidecar.read_boxes_sidecar``; the command line wins), so records and the model cache's
    key hold the boxes the run used."""
    if scfg.name != "xml" or not scfg.path or not os.path.isfile(str(scfg.path)):
        return  # load_scene names what is wrong
    if all(scfg[k] is not None for k in BOX_KEYS) and scfg.fov_range is not None and scfg.get("light_boxes"):
        return
    side = read_boxes_sidecar(str(scfg.path))
    if side is None:
        return
    for k in (*BOX_KEYS, "fov_range"):
        if scfg[k] is None and side[k] is not None:
            scfg[k] = side[k]
    if "light_boxes" in scfg and not scfg.light_boxes and side.get("light_boxes"):
        scfg.light_boxes = side["light_boxes"]


def load_scene_from_config(scfg):
    """The scene of a ``scene`` config section (an XML scene's boxes completed first:
    :func:`complete_scene_section`), with its movable objects declared (an area light's shape among
    them: that light is movable, rrf.scene.lights.with_movable_shapes)."""
    complete_scene_section(scfg)
    scene = declare_from_config(load_scene(scfg.name, scfg.path, scfg.light_box, scfg.camera_box, scfg.target_box,
                                            movable_lights=scfg.get("movable_lights"), portals=scfg.get("portals"),
                                            light_boxes=_plain(scfg.get("light_boxes")) or None), scfg)
    scene.lights = with_movable_shapes(scene.lights, scene.movable)  # an area light on a movable shape moves with it
    return scene


def _plain(value):
    """A config value as plain Python containers (OmegaConf's DictConfig/ListConfig), None as None."""
    from omegaconf import OmegaConf

    return OmegaConf.to_container(value) if OmegaConf.is_config(value) else value


def camera_from_config(ccfg, scene):
    """A Camera from a ``camera`` section, the scene's default camera filling what is unset."""
    d = scene.defaults
    return make_camera(
        ccfg.origin if ccfg.origin is not None else d.camera_origin,
        ccfg.target if ccfg.target is not None else d.camera_target,
        ccfg.up if ccfg.up is not None else d.camera_up,
        ccfg.fov if ccfg.fov is not None else d.camera_fov,
        ccfg.width,
        ccfg.height,
    )


def light_from_config(light, scene) -> np.ndarray:
    """The light position [x, y, z] (world units) of a ``light`` value, the scene's default when unset."""
    pos = np.asarray(light if light is not None else scene.defaults.light, np.float64)
    if pos.shape != (3,) or not np.isfinite(pos).all():
        raise ValueError(f"light must be [x,y,z] with finite values, got {light}")
    return pos


def obtain_model(cfg, scene):
    """(model, metrics, run_dir) of a command's config: ``run_dir=`` when given, else the model cache
    (``rrf.realtime.runs.obtain_model``), else trained now."""
    return runs.obtain_model(cfg, resolved_config(cfg), scene, cfg.get("run_dir"),
                             extra_meta={"seed": int(cfg.seed), "versions": package_versions()})
