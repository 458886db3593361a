"""Trained runs on disk: loading a run directory, and the model cache of commands that train on demand.

A run directory holds ``model.npz`` (rrf.model.checkpoint) and ``metrics.json`` (rrf.realtime.training).
The cache folder of a configuration is ``runs/models/<scene>-<hash>``, where the hash covers every
config section that training reads and the scene's fingerprint, so a changed scene or config trains
a new model instead of reusing a stale one.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Mapping

from rrf.model import checkpoint
from rrf.realtime.training import MODEL_FILE, train_scene
from rrf.scene.load import LoadedScene, load_scene
from rrf.scene.poses import declare_from_config

#: Config sections that decide what ``train_scene`` produces (the model cache key).
TRAINING_SECTIONS = ("scene", "data", "model", "partition", "train", "seed")


def load_run(run_dir: str | Path):
    """(scene, model, meta) of a trained run directory; the scene reloads from the stored config.

    Raises ValueError (one line) when the model is missing or was trained on another version of the scene."""
    path = Path(run_dir) / MODEL_FILE
    if not path.is_file():
        raise ValueError(f"run_dir {run_dir}: no {MODEL_FILE} (train with experiments.train_rrf first)")
    ck = checkpoint.load_checkpoint(path)
    meta = ck.meta.get("extra") or {}
    sc = meta.get("scene_config") or {}
    scene = load_scene(sc.get("name", ck.meta.get("scene_name")), sc.get("path"), sc.get("light_box"),
                       sc.get("camera_box"), sc.get("target_box"), movable_lights=sc.get("movable_lights"),
                       light_boxes=sc.get("light_boxes") or None,
                       portals=sc.get("portals"))
    declare_from_config(scene, sc)  # the run's declared movable objects (none: a static model)
    if scene.fingerprint != ck.meta.get("scene_fingerprint"):
        raise ValueError(f"run_dir {run_dir}: the model was trained on another version of scene {scene.name}")
    return scene, ck.model, meta


#: partition keys left out of the model's cache key at these values: the behaviour from before each
#: key existed, so the models made then keep their folders
UNKEYED_PARTITION = {"split_rule": "box", "grow_data": False, "holdout_share": 0.0, "noise_z": 0.0}


def _unkeyed(name: str, value) -> bool:
    off = UNKEYED_PARTITION.get(name, _UNSET)
    return off is not _UNSET and isinstance(value, bool) == isinstance(off, bool) and value == off


_UNSET = object()


def model_dir_for(resolved: Mapping, fingerprint: str = "", root: str = "runs/models") -> str:
    """Cache folder of the model a resolved config (plain dict) trains: the scene name plus a hash of
    the training sections and the scene's fingerprint."""
    key = {k: resolved[k] for k in TRAINING_SECTIONS}
    # which point lights a frame moves, and the portals the direct light is sampled through, do not
    # change the model (one unit point light in the light box; the targets are Mitsuba's)
    key["scene"] = {k: v for k, v in key["scene"].items() if k not in ("movable_lights", "portals")
                    and not (k == "light_boxes" and not v)}  # per-light boxes: in the key when given
    if "partition" in key:
        key["partition"] = {k: v for k, v in key["partition"].items() if not _unkeyed(k, v)}
    key["fingerprint"] = fingerprint
    h = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:10]
    return f"{root}/{resolved['scene']['name']}-{h}"


def obtain_model(cfg, resolved: Mapping, scene: LoadedScene, run_dir: str | None = None,
                 extra_meta: Mapping | None = None):
    """(model, metrics, run_dir): from ``run_dir`` when given, else from the cache, else trained now.

    ``cfg`` is the command's config (train_scene reads its training sections), ``resolved`` the same
    config as a plain dict (the cache key)."""
    explicit = bool(run_dir)
    run_dir = str(run_dir) if explicit else model_dir_for(resolved, scene.fingerprint)
    path = Path(run_dir) / MODEL_FILE
    metrics_path = Path(run_dir) / "metrics.json"
    if explicit or (path.exists() and metrics_path.exists()):
        _, model, _ = load_run(run_dir)
        return model, json.loads(metrics_path.read_text()), run_dir
    metrics = train_scene(scene, cfg, run_dir, scene_config=dict(resolved["scene"]), extra_meta=dict(extra_meta or {}))
    model = checkpoint.load_checkpoint(path, expected_fingerprint=scene.fingerprint).model
    return model, metrics, run_dir
