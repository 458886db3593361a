"""The cache folder of a generated scene: its meshes and textures, written once at first use.

A scene's files live in ``<root>/<name>-<hash>/`` where the hash covers the generator's parameters
and the source of the modules that generate it, so a changed generator writes a new folder and its
scene gets a new fingerprint (``builtin:NAME:<hash>``). Every file is written atomically; the
manifest (``scene.json``: the file list and the scene's counts) is written last, and a folder with a
manifest and all its files is reused as is (one that lost a file is written again). ``root`` is ``RRF_SCENE_CACHE`` when set, else ``.cache/scenes``.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path

import numpy as np

from frames.atomic import write_atomic, write_json_atomic
from rrf.scene.generated.mesh import Mesh, write_ply

DEFAULT_ROOT = ".cache/scenes"
MANIFEST = "scene.json"


def cache_root(root: str | os.PathLike | None = None) -> Path:
    return Path(root if root is not None else os.environ.get("RRF_SCENE_CACHE", DEFAULT_ROOT))


def generator_hash(name: str, params, modules: list) -> str:
    """16 hex digits of a hash of the scene name, its parameters (a dataclass) and the source bytes
    of ``modules`` (the code that turns the parameters into files)."""
    h = hashlib.sha256(name.encode() + b"\0")
    h.update(json.dumps(dataclasses.asdict(params), sort_keys=True).encode() + b"\0")
    for mod in modules:
        h.update(Path(mod.__file__).read_bytes())
    return h.hexdigest()[:16]


def write_png(path: Path, rgb: np.ndarray) -> None:
    """An 8-bit sRGB PNG of linear ``rgb`` (H, W, 3) in [0, 1], written atomically."""
    import imageio.v3 as iio

    lin = np.clip(np.asarray(rgb, np.float64), 0.0, 1.0)
    srgb = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
    img = np.round(srgb * 255.0).astype(np.uint8)
    write_atomic(path, lambda tmp: iio.imwrite(tmp, img, extension=".png"), suffix=".png")


def scene_folder(name: str, digest: str, make_files, root=None) -> tuple[Path, dict]:
    """(folder, manifest) of a generated scene, generating it when its folder has no manifest.

    ``make_files()`` returns (meshes: {file name: Mesh}, textures: {file name: (H, W, 3) array},
    counts: dict); the manifest records the counts and each mesh's triangle count."""
    folder = cache_root(root) / f"{name}-{digest}"
    manifest = folder / MANIFEST
    if manifest.is_file():
        info = json.loads(manifest.read_text())
        if all((folder / f).is_file() for f in [*info["meshes"], *info["textures"]]):
            return folder, info
    meshes, textures, counts = make_files()
    folder.mkdir(parents=True, exist_ok=True)
    for fname, mesh in meshes.items():
        write_atomic(folder / fname, lambda tmp, m=mesh: write_ply(tmp, m), suffix=".ply")
    for fname, rgb in textures.items():
        write_png(folder / fname, rgb)
    info = {"name": name, "hash": digest, "counts": counts,
            "meshes": {f: m.triangles for f, m in meshes.items()}, "textures": sorted(textures)}
    write_json_atomic(manifest, info)
    return folder, info


def mesh_shape(folder: Path, fname: str, bsdf: dict) -> dict:
    """A Mitsuba ``ply`` shape dict of a cached mesh file."""
    return {"type": "ply", "filename": str(folder / fname), "bsdf": bsdf}


__all__ = ["Mesh", "cache_root", "generator_hash", "scene_folder", "mesh_shape", "write_png"]
