"""Image-based bidirectional scene reprojection (Yang et al., SIGGRAPH Asia 2011) in pure JAX.

Works on frame buffers only (frames.exr.FrameBuffers); never imports Mitsuba or rrf/.
Modules: sample (lookups), search (fixed-point gather), init (seeds), blend (visibility and
shading), kernel (the B-frames of an interval, one compiled program per frame), dense (the plain reference
kernel), profile (memory floor, stage times), interpolate (API), baselines, evaluate (benchmark
table), run (frame files in and out), synthetic (procedural test scenes with exact flows and ground
truth).

Heavy modules (JAX) load lazily, so ``import reproject.run`` stays cheap for argument checking.
"""
from __future__ import annotations

import importlib

_EXPORTS = {
    "SearchParams": "params",
    "interpolate": "interpolate",
    "reproject_alpha": "interpolate",
    "BFrame": "interpolate",
    "run_interpolation": "run",
    "evaluate": "evaluate",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module 'reproject' has no attribute {name!r}")
