"""PNG pictures of frames: the one tone map and the one PNG writer.

The tone map is ``frames.metrics.to_png_uint8``: linear radiance clamped to [0, 1], sRGB-encoded and
quantised to 8 bits, the image PSNR is computed on. A frame file ``FILE.exr`` gets its preview beside
it as ``FILE.png``; every write is atomic (``frames.atomic``), so a failed one leaves nothing.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .atomic import write_atomic
from .metrics import to_png_uint8


def write_png(path: str | os.PathLike, img_uint8: np.ndarray) -> Path:
    """Write an (H, W), (H, W, 3) or (H, W, 4) uint8 image as a PNG atomically (folders made as needed)."""
    import imageio.v3 as iio

    path = Path(path)
    img = np.asarray(img_uint8)
    if img.dtype != np.uint8 or not (img.ndim == 2 or (img.ndim == 3 and img.shape[-1] in (3, 4))):
        raise ValueError(f"{path}: a PNG needs an (H, W[, 3|4]) uint8 image, got {img.dtype} {img.shape}")
    write_atomic(path, lambda tmp: iio.imwrite(tmp, img, extension=".png"), suffix=".png")
    return path


def preview_path(exr_path: str | os.PathLike) -> Path:
    """Where the preview of a frame file goes: ``FILE.exr`` -> ``FILE.png`` (same folder)."""
    return Path(exr_path).with_suffix(".png")


def write_preview(exr_path: str | os.PathLike, rgb: np.ndarray) -> Path:
    """Write the tone-mapped preview of linear radiance ``rgb`` (H, W, 3) beside ``exr_path``; its path."""
    return write_png(preview_path(exr_path), to_png_uint8(rgb))


def write_previews(exr_paths, rgbs) -> list[Path]:
    """``write_preview`` for each (frame file, radiance) pair; on a failure the previews already
    written are removed before the error propagates."""
    written: list[Path] = []
    try:
        for path, rgb in zip(exr_paths, rgbs, strict=True):
            written.append(write_preview(path, rgb))
    except BaseException:
        for p in written:
            p.unlink(missing_ok=True)
        raise
    return written
