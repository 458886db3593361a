"""Frame files in, B-frame files out: the library side of ``python -m experiments.interpolate``.

``run_interpolation(prev_path, next_path, n, out_dir, params)`` reads I-frame ``prev_path``
(R, G, B, Z, fwd.*) and ``next_path`` (R, G, B, Z, bwd.*), validates everything (files,
channels, values, sizes, n, params) before writing anything, then writes ``out_dir/b_K.exr``
(R, G, B, fail, rejected) for K = 1..n-1 and ``out_dir/interpolate.json`` =
{"n", "frames": [{"k", "alpha", "ms", "fail_fraction", "rejected_fraction"}, ...], ...}; every file atomically, and
on a failure while writing it removes what it wrote. Bad input raises ValueError (FrameFileError
is one) with a one-line message. JAX is imported only after the frame files have been checked.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from frames.atomic import write_json_atomic
from frames.exr import FrameFileError, read_buffers, write_frame

from .checks import Fallback, SearchFields, config_key
from .flow_hints import FLOW_SOURCES


def params_from_config(section: Mapping[str, Any] | None) -> tuple[dict, str]:
    """SearchParams keyword arguments and the fallback name from a ``reproject`` config section (config
    keys as ``reproject.checks.config_key`` names them; no JAX needed)."""
    section = dict(section or {})
    fallback = str(section.pop("fallback", Fallback.residual))
    fields = {config_key(f): f.name for f in dataclasses.fields(SearchFields)}
    unknown = sorted(set(section) - set(fields))
    if unknown:
        raise ValueError(f"unknown reproject config keys {unknown}; known: {sorted(fields) + ['fallback']}")
    if fallback not in tuple(Fallback):
        raise ValueError(f"reproject.fallback={fallback} needs a renderer callback; the interpolate command supports only 'residual'")
    kwargs = {fields[k]: (str(v) if isinstance(v, str) else v) for k, v in section.items()}
    SearchFields(**kwargs)  # validates (one-line ValueError)
    return kwargs, fallback


def params_record(params: SearchFields, fallback) -> dict:
    """The search parameters under their config keys (plain values), and the fallback."""
    rec = {config_key(f): getattr(params, f.name) for f in dataclasses.fields(SearchFields)}
    rec.update(eps1=float(params.eps1), eps2=float(params.eps2), color_tol=float(params.color_tol))
    rec["fallback"] = fallback if isinstance(fallback, str) else "callback"
    return rec


def _write_json_atomic(path: Path, obj) -> None:
    write_json_atomic(path, obj)


def _read_iframe(path, flow: str):
    """An I-frame file with its ``flow`` channels (``fwd`` or ``bwd``). A file that has the other
    channels but not these fails with the reader's line (the file and the channel) and where frames with
    that flow come from."""
    frame = read_buffers(path)
    if getattr(frame, flow) is None:
        try:
            read_buffers(path, need_fwd=flow == "fwd", need_bwd=flow == "bwd")
        except FrameFileError as exc:
            raise FrameFileError(f"{exc}: {FLOW_SOURCES[flow]}") from None
    return frame


def run_interpolation(prev_path, next_path, n, out_dir, params=None, fallback="residual", extra=None) -> dict:
    """Interpolate the frame files and write the B-frames; returns the interpolate.json record.

    The record names the JAX backend (``backend``); ``extra`` (e.g. the resolved config and package
    versions of the command) is merged into it.

    params: a reproject.params.SearchParams, a dict of its keyword arguments, or None (defaults).
    """
    for key, val in (("prev", prev_path), ("next", next_path), ("out_dir", out_dir)):
        if val is None or str(val) == "":
            raise ValueError(f"{key}= is required (python -m experiments.interpolate prev=A.exr next=B.exr n=N out_dir=DIR)")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be an integer >= 1 (number of frame intervals), got {n!r}")
    n = int(n)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out_dir {out} exists and is not a directory")
    prev = _read_iframe(prev_path, "fwd")
    nxt = _read_iframe(next_path, "bwd")
    if prev.depth.shape != nxt.depth.shape:
        (h0, w0), (h1, w1) = prev.depth.shape, nxt.depth.shape
        raise FrameFileError(f"frame sizes differ: {prev_path} is {w0}x{h0}, {next_path} is {w1}x{h1} (WxH)")

    import jax  # JAX from here on

    from .interpolate import interpolate
    from .params import SearchParams

    if params is None:
        params = SearchParams()
    elif isinstance(params, Mapping):
        params = SearchParams(**params)
    elif not isinstance(params, SearchParams):
        raise ValueError(f"params must be a SearchParams or a mapping, got {type(params).__name__}")
    frames = interpolate(prev, nxt, n, params, fallback=fallback)
    record = {
        "n": n,
        "frames": [{"k": f.k, "alpha": f.alpha, "ms": f.ms, "fail_fraction": float(np.mean(f.unconverged)),
                    "rejected_fraction": float(np.mean(f.rejected))} for f in frames],
        "prev": str(prev_path), "next": str(next_path),
        "width": int(prev.depth.shape[1]), "height": int(prev.depth.shape[0]),
        "params": params_record(params, fallback),
        "backend": jax.default_backend(),
        **dict(extra or {}),
    }

    created_dir = not out.exists()
    written: list[Path] = []
    try:
        out.mkdir(parents=True, exist_ok=True)
        for f in frames:
            path = out / f"b_{f.k}.exr"
            write_frame(path, f.frame_channels())
            written.append(path)
        _write_json_atomic(out / "interpolate.json", record)
    except BaseException:
        for path in written:
            path.unlink(missing_ok=True)
        if created_dir:
            try:
                out.rmdir()
            except OSError:
                pass
        raise
    return record


def run_from_config(cfg, extra=None) -> dict:
    """``run_interpolation`` from a Hydra config with keys prev, next, n, out_dir and a reproject section."""
    section = cfg.get("reproject") if hasattr(cfg, "get") else None
    kwargs, fallback = params_from_config(section)
    return run_interpolation(cfg.get("prev"), cfg.get("next"), cfg.get("n"), cfg.get("out_dir"), kwargs, fallback,
                             extra=extra)
