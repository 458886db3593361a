"""Baselines in the same harness as the bidirectional method; rgb is linear radiance (H, W, 3).

- ``reverse_reprojection``: one-directional gather, the forward search alone (plain seed) into
  I_t; pixels whose search did not converge keep I_t at the same pixel (fail mask set).
- ``forward_splat``: scatter every pixel of I_t to round(p + alpha V^f_t[p].xy), nearest-pixel
  splats with a z-buffer on the extrapolated depth Z_t + alpha V^f_t.z (ties: the later source
  pixel in row-major order); holes keep I_t at the same pixel (fail mask set).
- ``crossfade``: (1 - alpha) I_t + alpha I_{t+1}, no motion at all.
- ``ffmpeg_minterpolate``: ffmpeg's motion-compensated ``minterpolate`` (mi_mode=mci) on the two
  sRGB-encoded, 8-bit I-frames; decoded back to linear by the inverse sRGB curve, so it is
  bounded by [0, 1] and quantised. Raises FFmpegUnavailable when no ffmpeg binary is found.
"""
from __future__ import annotations

import os
import subprocess
import tempfile
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from frames.metrics import to_png_uint8

from .blend import converged
from .sample import bilinear, pixel_centers
from .search import fixed_point_search


class BaselineFrame(NamedTuple):
    rgb: jnp.ndarray  # (H, W, 3)
    fail: jnp.ndarray  # (H, W) bool


class FFmpegUnavailable(RuntimeError):
    """No usable ffmpeg binary (imageio_ffmpeg missing, or its binary absent)."""


@partial(jax.jit, static_argnames=("iterations",))
def reverse_reprojection(rgb0, z0, vf, alpha, eps1=0.5, iterations: int = 3) -> BaselineFrame:
    """Forward fixed-point search from the pixel itself; colour I_t[q^f] (bilinear)."""
    h, w = z0.shape
    p = pixel_centers(h, w, rgb0.dtype)
    res = fixed_point_search(vf, z0, alpha, p, iterations)
    ok = converged(res, eps1)
    rgb = jnp.where(ok[..., None], bilinear(rgb0, res.pos), rgb0)
    return BaselineFrame(rgb=rgb, fail=~ok)


@jax.jit
def forward_splat(rgb0, z0, vf, alpha) -> BaselineFrame:
    """Z-buffered nearest-pixel forward splatting of I_t by alpha * V^f_t."""
    h, w = z0.shape
    n = h * w
    p = pixel_centers(h, w, rgb0.dtype)
    a = jnp.asarray(alpha, rgb0.dtype)
    tgt = p + a * vf[..., :2]
    # Destination pixel of each source pixel; off-screen splats go to a dummy slot n.
    on = (tgt[..., 0] >= 0) & (tgt[..., 0] < w) & (tgt[..., 1] >= 0) & (tgt[..., 1] < h)
    j = jnp.floor(jnp.clip(tgt[..., 0], 0, w - 1)).astype(jnp.int32)
    i = jnp.floor(jnp.clip(tgt[..., 1], 0, h - 1)).astype(jnp.int32)
    dst = jnp.where(on, i * w + j, n).reshape(-1)
    z = (z0 + a * vf[..., 2]).reshape(-1)  # +inf background stays +inf
    zbuf = jnp.full((n + 1,), jnp.inf, z.dtype).at[dst].min(z)
    src = jnp.arange(n, dtype=jnp.int32)
    # A source wins when its depth equals the minimum at its destination (the later one on ties).
    # Every on-screen splat of depth +inf also "wins" an empty (inf) slot: that is a real splat.
    wins = z <= zbuf[dst]
    winner = jnp.full((n + 1,), -1, jnp.int32).at[dst].max(jnp.where(wins, src, -1))[:n]
    hit = winner >= 0
    flat = rgb0.reshape(n, 3)
    rgb = jnp.where(hit[:, None], flat[jnp.maximum(winner, 0)], flat)
    return BaselineFrame(rgb=rgb.reshape(h, w, 3), fail=~hit.reshape(h, w))


@jax.jit
def crossfade(rgb0, rgb1, alpha) -> BaselineFrame:
    a = jnp.asarray(alpha, rgb0.dtype)
    rgb = (1.0 - a) * rgb0 + a * rgb1
    return BaselineFrame(rgb=rgb, fail=jnp.zeros(rgb0.shape[:2], bool))


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    """Inverse of frames.metrics.srgb_encode on [0, 1] values (IEC 61966-2-1)."""
    c = np.clip(np.asarray(encoded, np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def ffmpeg_exe() -> str:
    """Path of the ffmpeg binary shipped with imageio_ffmpeg, else FFmpegUnavailable."""
    try:
        import imageio_ffmpeg

        exe = imageio_ffmpeg.get_ffmpeg_exe()
    except Exception as exc:  # ImportError, or RuntimeError when no binary is found
        raise FFmpegUnavailable(f"ffmpeg is not available: {exc}") from None
    if not exe or not os.path.isfile(exe):
        raise FFmpegUnavailable(f"ffmpeg is not available: {exe!r} is not a file")
    return exe


def ffmpeg_minterpolate(rgb0: np.ndarray, rgb1: np.ndarray, n: int, timeout_s: float = 120.0) -> list[np.ndarray]:
    """The n - 1 frames at alpha = k / n from ``ffmpeg -vf minterpolate=fps=n:mi_mode=mci``, linear float32.

    The I-frames are written as sRGB PNGs and read at 1 fps; a copy of the last frame is
    appended because minterpolate emits nothing for the final input interval otherwise (the bundled
    ffmpeg 7). Scene-change detection is off (scd=none): on small frames it
    mistakes motion for a cut and repeats frames. Output is read as raw rgb24 from a pipe.
    """
    import imageio.v3 as iio

    exe = ffmpeg_exe()
    n = int(n)
    if n < 2:
        return []
    h0, w0 = np.asarray(rgb0).shape[:2]
    # minterpolate emits nothing for frames under 32 px on a side: pad by edge replication, crop after.
    h, w = max(h0, 32), max(w0, 32)
    pad = lambda img: np.pad(np.asarray(img), ((0, h - h0), (0, w - w0), (0, 0)), mode="edge")
    with tempfile.TemporaryDirectory(prefix="minterp_") as tmp:
        for idx, img in enumerate((rgb0, rgb1, rgb1), start=1):
            iio.imwrite(os.path.join(tmp, f"f_{idx}.png"), to_png_uint8(pad(img)))
        cmd = [exe, "-nostdin", "-v", "error", "-framerate", "1", "-i", os.path.join(tmp, "f_%d.png"),
               "-vf", f"minterpolate=fps={n}:mi_mode=mci:scd=none", "-f", "rawvideo", "-pix_fmt", "rgb24", "-"]
        proc = subprocess.run(cmd, capture_output=True, timeout=timeout_s)
    if proc.returncode != 0:
        msg = proc.stderr.decode(errors="replace").strip().splitlines()
        raise RuntimeError(f"ffmpeg minterpolate failed: {msg[-1] if msg else proc.returncode}")
    data = np.frombuffer(proc.stdout, np.uint8)
    if data.size % (h * w * 3) != 0 or data.size // (h * w * 3) < n:
        raise RuntimeError(f"ffmpeg minterpolate returned {data.size} bytes, expected at least {n} frames of {w}x{h}")
    frames = data.reshape(-1, h, w, 3)
    return [srgb_decode(frames[k, :h0, :w0] / 255.0).astype(np.float32) for k in range(1, n)]
