"""Path-traced references kept on disk, so a benchmark rerun does not trace them again.

A reference depends only on the scene and its state (fingerprint of the scene and its assets,
object poses, light position and intensity), the camera, the sample count, the seed and Mitsuba
(variant and version): never on a model. ``cached_reference`` keys a file by all of these, so any
change traces anew, and a file that does not load is traced again and replaced. Files:
``cache_dir/<key>.npz`` with the three images and the seconds the first trace took.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from frames.atomic import write_atomic
from rrf.scene.camera import Camera
from rrf.scene.load import LoadedScene
from rrf.scene.reference import Reference, render_reference

REFERENCE_CACHE_VERSION = 1


def _spot_poses(scene: LoadedScene) -> dict:
    """{"spots": poses} of the spot lights off their rest pose (rrf.scene.spot_lights), {} when none
    is (so the keys of every other scene do not change)."""
    moved = {k: np.asarray(M, np.float64).round(12).tolist() for k, M in sorted((scene.spot_poses or {}).items())
             if not np.array_equal(M, np.eye(4))}
    return {"spots": moved} if moved else {}


def reference_key(scene: LoadedScene, cam: Camera, spp: int, seed: int) -> str:
    """20 hex digits naming one reference: everything its pixels depend on."""
    from rrf.scene.backend import mitsuba_module

    mi = mitsuba_module()
    blob = json.dumps({
        "v": REFERENCE_CACHE_VERSION, "mitsuba": [mi.variant(), mi.__version__],
        "scene": scene.fingerprint, "poses": np.asarray(scene.poses, np.float64).round(12).tolist(),
        "light": np.asarray(scene.light_position, np.float64).tolist(),
        "intensity": np.asarray(scene.light_intensity, np.float64).tolist(),
        "camera": [np.asarray(cam.origin, np.float64).tolist(), np.asarray(cam.target, np.float64).tolist(),
                   np.asarray(cam.up, np.float64).tolist(), float(cam.fov), int(cam.width), int(cam.height)],
        "spp": int(spp), "seed": int(seed),
        **_spot_poses(scene),
        # every point light on (rrf.scene.point_lights.lights_on): their positions and intensities
        **({"lights_on": [np.asarray(a, np.float64).tolist() for a in scene.lights_on]} if getattr(scene, "lights_on", None) else {}),
    }, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def cached_reference(scene: LoadedScene, cam: Camera, spp: int, seed: int, cache_dir: str | os.PathLike | None,
                     progress=None) -> tuple[Reference, bool]:
    """(reference, loaded): ``render_reference(scene, cam, spp, seed)`` read from ``cache_dir`` when an
    earlier call stored it, else traced and stored there; ``cache_dir=None`` traces without a cache.
    ``reference.seconds`` is the trace's own time either way (the time it took when it was traced)."""
    if cache_dir is None:
        return render_reference(scene, cam, spp, seed=seed, progress=progress), False
    path = Path(cache_dir) / f"{reference_key(scene, cam, spp, seed)}.npz"
    shape = (int(cam.height), int(cam.width), 3)
    if path.exists():
        try:
            with np.load(path) as z:
                ref = Reference(full=z["full"], direct=z["direct"], indirect=z["indirect"], spp=int(z["spp"]),
                                seconds=float(z["seconds"]))
            if ref.full.shape == shape and ref.spp == int(spp) and all(np.isfinite(a).all() for a in ref[:3]):
                return ref, True
        except (OSError, KeyError, ValueError):
            pass  # unreadable or partial: trace it again below and replace the file
    ref = render_reference(scene, cam, spp, seed=seed, progress=progress)
    path.parent.mkdir(parents=True, exist_ok=True)

    def _write(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, full=ref.full, direct=ref.direct, indirect=ref.indirect, spp=ref.spp, seconds=ref.seconds)

    write_atomic(path, _write, suffix=".tmp.npz")
    return ref, False
