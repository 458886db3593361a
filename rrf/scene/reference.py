"""Path-traced references at exact pixel centres, split into direct and indirect light.

Indirect-only radiance is ``path(max_depth=-1) - path(max_depth=2)`` traced with the same sampler
seed and rays, so the direct part cancels exactly (docs/design.md). Pixel rays go through pixel centres
(no sub-pixel jitter) so references line up with the G-buffer of the RRF renderer. Radiance is
linear RGB; the point light's intensity is the scene's.
"""
from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from rrf.scene.backend import is_vectorized, mitsuba_module
from rrf.scene.camera import Camera, primary_rays
from rrf.scene.gbuffer import ray_arrays, vector_rows
from rrf.scene.load import LoadedScene

MAX_LANES = 1 << 20  # rays per Mitsuba launch: bounds memory on a 24 GiB, 2-core machine


class Reference(NamedTuple):
    """Per-pixel mean radiance (H, W, 3) float32 of ``spp`` paths; ``seconds`` wall time."""

    full: np.ndarray
    direct: np.ndarray
    indirect: np.ndarray
    spp: int
    seconds: float


_CACHE: dict = {}


def _integrator(max_depth: int):
    """One path integrator per depth and process (new plugin objects would recompile kernels)."""
    key = ("path", int(max_depth))
    if key not in _CACHE:
        mi = mitsuba_module()
        _CACHE[key] = mi.load_dict({"type": "path", "max_depth": int(max_depth), "hide_emitters": False})
    return _CACHE[key]


def _sampler():
    if "sampler" not in _CACHE:
        _CACHE["sampler"] = mitsuba_module().load_dict({"type": "independent", "sample_count": 1})
    return _CACHE["sampler"]


def trace_paths(scene: LoadedScene, origins: np.ndarray, dirs: np.ndarray, spp: int, seed: int, max_depth: int,
                progress=None) -> np.ndarray:
    """Mean radiance (N, 3) float64 over ``spp`` paths per ray, with Mitsuba's path integrator.

    The same (seed, rays, spp) gives the same random numbers for any ``max_depth``.
    """
    if spp < 1:
        raise ValueError(f"spp must be >= 1, got {spp}")
    mi = mitsuba_module()
    integ = _integrator(max_depth)
    n = len(origins)
    acc = np.zeros((n, 3), np.float64)
    if not is_vectorized():
        sampler = mi.load_dict({"type": "independent", "sample_count": spp})
        for k in range(n):
            sampler.seed(seed * 1_000_003 + k, 1)
            ray = mi.Ray3f(mi.Point3f(*origins[k]), mi.Vector3f(*dirs[k]))
            for _ in range(spp):
                L, _, _ = integ.sample(scene.mi_scene, sampler, ray, None, True)
                acc[k] += np.array(L).ravel()
                sampler.advance()
            if progress is not None:
                progress(spp / n)  # progress counts samples per pixel, as in the vectorised loop
        return acc / spp
    per_launch = max(1, MAX_LANES // max(n, 1))
    row_chunk = n if n <= MAX_LANES else MAX_LANES
    done = 0
    launch = 0
    while done < spp:
        s = min(per_launch, spp - done)
        for r0 in range(0, n, row_chunk):
            r1 = min(n, r0 + row_chunk)
            m = r1 - r0
            o = np.repeat(origins[r0:r1], s, axis=0)
            d = np.repeat(dirs[r0:r1], s, axis=0)
            sampler = _sampler()
            sampler.seed(int((seed * 7919 + launch * 104729 + r0) & 0x7FFFFFFF), m * s)
            ray = mi.Ray3f(*ray_arrays(o, d))
            L, _, _ = integ.sample(scene.mi_scene, sampler, ray, None, True)
            vals = vector_rows(L).reshape(m, s, 3)
            acc[r0:r1] += vals.sum(axis=1)
        done += s
        launch += 1
        if progress is not None:
            progress(s)
    return acc / spp


def render_reference(scene: LoadedScene, cam: Camera, spp: int, seed: int = 0, progress=None) -> Reference:
    """Full, direct (max_depth=2) and indirect (difference) radiance at pixel centres."""
    t0 = time.perf_counter()
    o, d = primary_rays(cam)
    full = trace_paths(scene, o, d, spp, seed, -1, progress)
    direct = trace_paths(scene, o, d, spp, seed, 2, None)
    H, W = cam.height, cam.width
    indirect = full - direct
    shape = (H, W, 3)
    return Reference(
        full=full.reshape(shape).astype(np.float32),
        direct=direct.reshape(shape).astype(np.float32),
        indirect=indirect.reshape(shape).astype(np.float32),
        spp=int(spp),
        seconds=time.perf_counter() - t0,
    )
