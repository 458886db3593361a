"""Frame files: one single-part scanline EXR per frame, float32 channels (see docs/design.md, Contracts).

Screen convention: pixel (row i, column j) has its centre at (x, y) = (j + 0.5, i + 0.5), x to the
right, y down. Radiance is linear (not sRGB). ``Z`` is view depth along the camera's forward axis in
world units, ``+inf`` where nothing is hit. ``fwd.*`` / ``bwd.*`` hold screen displacement in pixels
(X, Y) and the change of view depth (Z) to the next / previous frame.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable, Mapping, NamedTuple

import numpy as np

from .atomic import write_atomic

RGB = ("R", "G", "B")
FWD = ("fwd.X", "fwd.Y", "fwd.Z")
BWD = ("bwd.X", "bwd.Y", "bwd.Z")
DIRECT = ("direct.R", "direct.G", "direct.B")
INDIRECT = ("indirect.R", "indirect.G", "indirect.B")

# Channels whose values must be finite (radiance and flows). Z may be +inf (background); NaN never.
_FINITE_PREFIXES = ("R", "G", "B", "direct.", "indirect.", "fwd.", "bwd.", "fail")


class FrameFileError(ValueError):
    """A frame file is missing, unreadable, or breaks the contract. The message is one line."""


class FrameBuffers(NamedTuple):
    """The buffers reprojection needs, as float32 arrays of shape (H, W[, 3]).

    rgb: linear radiance (H, W, 3); depth: view depth (H, W), +inf for background;
    fwd / bwd: flow (H, W, 3) = (dx px, dy px, dz world units) or None when absent.
    """

    rgb: np.ndarray
    depth: np.ndarray
    fwd: np.ndarray | None = None
    bwd: np.ndarray | None = None


def _is_finite_channel(name: str) -> bool:
    return name in RGB or name == "fail" or any(name.startswith(p) for p in _FINITE_PREFIXES if p.endswith("."))


def write_frame(path: str | os.PathLike, channels: Mapping[str, np.ndarray]) -> None:
    """Write named (H, W) channels as float32 to ``path`` atomically (temporary file, then rename).

    Raises FrameFileError when channels are empty, not 2-D, of different sizes, or hold NaN (any
    channel) or infinities (any channel but ``Z``). Nothing is left at ``path`` on error.
    """
    import OpenEXR

    path = Path(path)
    if not channels:
        raise FrameFileError(f"{path}: no channels to write")
    arrays: dict[str, np.ndarray] = {}
    shape = None
    for name, value in channels.items():
        a = np.ascontiguousarray(np.asarray(value, dtype=np.float32))
        if a.ndim != 2:
            raise FrameFileError(f"{path}: channel {name!r} must be 2-D (H, W), got shape {a.shape}")
        if shape is None:
            shape = a.shape
        elif a.shape != shape:
            raise FrameFileError(f"{path}: channel {name!r} has size {a.shape}, expected {shape}")
        _check_values(path, name, a)
        arrays[name] = a
    if shape[0] < 1 or shape[1] < 1:
        raise FrameFileError(f"{path}: empty image of size {shape}")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    write_atomic(path, lambda tmp: OpenEXR.File(header, arrays).write(tmp), suffix=".tmp.exr")


def _check_values(path, name: str, a: np.ndarray) -> None:
    if np.isnan(a).any():
        raise FrameFileError(f"{path}: channel {name!r} contains NaN")
    if name == "Z":
        if (a == -np.inf).any() or (a < 0).any():
            raise FrameFileError(f"{path}: channel 'Z' has negative depth")
    elif _is_finite_channel(name) and not np.isfinite(a).all():
        raise FrameFileError(f"{path}: channel {name!r} contains infinite values")


def read_frame(path: str | os.PathLike, required: Iterable[str] = ()) -> dict[str, np.ndarray]:
    """Read every channel of a frame file as float32 (H, W) arrays, validating the contract.

    ``required`` names channels that must be present. Raises FrameFileError with a one-line message
    naming the file and the channel for: a missing file, an unreadable file, a multi-part file, a
    missing channel, NaN anywhere, infinite radiance or flow, negative depth.
    """
    import OpenEXR

    path = Path(path)
    if not path.is_file():
        raise FrameFileError(f"{path}: no such frame file")
    try:
        f = OpenEXR.File(str(path), separate_channels=True)
        parts = f.parts
    except Exception as exc:  # OpenEXR raises plain exceptions with multi-line text
        raise FrameFileError(f"{path}: not a readable EXR file ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    if len(parts) != 1:
        raise FrameFileError(f"{path}: expected a single-part EXR, found {len(parts)} parts")
    out: dict[str, np.ndarray] = {}
    for name, ch in f.channels().items():
        a = np.asarray(ch.pixels)
        if a.ndim != 2:
            raise FrameFileError(f"{path}: channel {name!r} is not a single channel (shape {a.shape})")
        out[name] = a.astype(np.float32, copy=False)
    for name in required:
        if name not in out:
            raise FrameFileError(f"{path}: missing channel {name!r}")
    for name, a in out.items():
        _check_values(path, name, a)
    return out


def stack(channels: Mapping[str, np.ndarray], names: Iterable[str]) -> np.ndarray:
    """Stack the named (H, W) channels into an (H, W, len(names)) float32 array."""
    return np.stack([channels[n] for n in names], axis=-1).astype(np.float32, copy=False)


def unstack(prefix_names: Iterable[str], array: np.ndarray) -> dict[str, np.ndarray]:
    """Inverse of ``stack``: split an (H, W, C) array into named (H, W) channels."""
    names = list(prefix_names)
    if array.shape[-1] != len(names):
        raise FrameFileError(f"expected {len(names)} channels for {names}, got array of shape {array.shape}")
    return {n: np.asarray(array[..., i], dtype=np.float32) for i, n in enumerate(names)}


def read_buffers(path: str | os.PathLike, need_fwd: bool = False, need_bwd: bool = False) -> FrameBuffers:
    """Read the reprojection buffers of a frame file; flows are loaded when present or required."""
    req = list(RGB) + ["Z"] + (list(FWD) if need_fwd else []) + (list(BWD) if need_bwd else [])
    ch = read_frame(path, required=req)
    fwd = stack(ch, FWD) if all(n in ch for n in FWD) else None
    bwd = stack(ch, BWD) if all(n in ch for n in BWD) else None
    return FrameBuffers(rgb=stack(ch, RGB), depth=ch["Z"], fwd=fwd, bwd=bwd)


def buffers_to_channels(frame: FrameBuffers) -> dict[str, np.ndarray]:
    """Channels of a FrameBuffers, ready for write_frame."""
    ch = unstack(RGB, frame.rgb)
    ch["Z"] = np.asarray(frame.depth, np.float32)
    if frame.fwd is not None:
        ch.update(unstack(FWD, frame.fwd))
    if frame.bwd is not None:
        ch.update(unstack(BWD, frame.bwd))
    return ch
