"""Mitsuba's path tracer as a measured peer: a ladder callback over a camera's pixel centres, the
spp ladder against a reference, a high-spp reference of a subset of pixels, and a reference's own noise.
Full radiance (all bounces) throughout; seeds are explicit."""
from __future__ import annotations

import time
from typing import Callable, Sequence

import numpy as np

from frames import metrics
from report.ladder import spp_ladder
from rrf.scene.camera import Camera, primary_rays


def path_tracer(scene, cam: Camera, seed: int, stride: int = 1, warm_spps: Sequence[int] = ()
                ) -> Callable[[int, int], np.ndarray]:
    """Mitsuba path tracing (full radiance, pixel centres, the whole frame) as a ladder callback
    ``render(spp, round) -> image``: the pixels ``[::stride, ::stride]`` of the frame, seed
    ``seed + 1000 * round + spp``. The launch sizes of ``warm_spps`` are compiled first (untimed)."""
    from rrf.scene.reference import MAX_LANES, trace_paths

    o, d = primary_rays(cam)
    per_launch = max(1, MAX_LANES // max(len(o), 1))
    for s in sorted({min(int(s), per_launch) for s in warm_spps}):
        trace_paths(scene, o, d, s, seed - 1, -1)

    def render(spp: int, r: int) -> np.ndarray:
        img = trace_paths(scene, o, d, int(spp), seed + 1000 * r + int(spp), -1)
        return img.reshape(cam.height, cam.width, 3)[::stride, ::stride]

    return render


def path_tracing_ladder(scene, cam: Camera, reference: np.ndarray, spps: Sequence[int], repeats: int, seed: int,
                        stop_below: float | None = None, min_spp: int = 1, stride: int = 1,
                        keep: np.ndarray | None = None) -> list[dict]:
    """``report.ladder.spp_ladder`` of Mitsuba's path tracer (:func:`path_tracer`, every launch size
    compiled first) against ``reference``, the pixels ``[::stride, ::stride]`` of the frame
    (``relmse_kept``: only where ``keep``)."""
    return spp_ladder(path_tracer(scene, cam, seed, stride, spps), reference, spps, repeats, stop_below, min_spp, keep)


def reference_noise(scene, cam: Camera, spp: int, seed: int) -> float:
    """relMSE of one ``spp`` reference against the truth, estimated from two independent
    references a, b: E[relMSE(a, b)] ~ 2 * noise, so this returns relMSE(a, b) / 2."""
    from rrf.scene.reference import render_reference

    a = render_reference(scene, cam, spp, seed=seed).full
    b = render_reference(scene, cam, spp, seed=seed + 104729).full
    return 0.5 * metrics.relmse(a, b)


def high_spp_reference(scene, cam: Camera, spp: int, seed: int, light=None, stride: int = 1) -> tuple[np.ndarray, float]:
    """Full radiance at ``spp`` of the pixels ``[::stride, ::stride]`` (the equal-quality reference;
    a stride of 2 buys 4x the spp for the same cost: relMSE is a per-pixel mean, which the strided
    subset estimates without bias) and its seconds. ``light`` moves the scene's light there first
    (it stays there, for the ladder)."""
    from rrf.scene.reference import trace_paths

    if light is not None:
        scene.set_light(light)
    o, d = primary_rays(cam)
    sel = np.zeros((cam.height, cam.width), bool)
    sel[::stride, ::stride] = True
    sel = sel.reshape(-1)
    t0 = time.perf_counter()
    img = trace_paths(scene, o[sel], d[sel], int(spp), seed, -1)
    h, w = len(range(0, cam.height, stride)), len(range(0, cam.width, stride))
    return img.reshape(h, w, 3).astype(np.float32), time.perf_counter() - t0
