"""Image metrics of docs/design.md: relMSE on linear radiance, PSNR on clamped sRGB, FLIP (flip-evaluator)."""
from __future__ import annotations

import numpy as np


def relmse(x: np.ndarray, ref: np.ndarray, eps: float = 0.01) -> float:
    """mean((x - ref)^2 / (ref^2 + eps)) over pixels and channels, linear radiance."""
    x = np.asarray(x, np.float64)
    ref = np.asarray(ref, np.float64)
    if x.shape != ref.shape:
        raise ValueError(f"relmse: shapes differ: {x.shape} vs {ref.shape}")
    return float(np.mean((x - ref) ** 2 / (ref**2 + eps)))


def relmse_map(x: np.ndarray, ref: np.ndarray, eps: float = 0.01) -> np.ndarray:
    """Per-pixel relMSE (mean over the last, channel, axis)."""
    x = np.asarray(x, np.float64)
    ref = np.asarray(ref, np.float64)
    return np.mean((x - ref) ** 2 / (ref**2 + eps), axis=-1)


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """Linear radiance to sRGB-encoded values clamped to [0, 1] (IEC 61966-2-1 transfer curve)."""
    c = np.clip(np.asarray(linear, np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)


def psnr(x: np.ndarray, ref: np.ndarray, max_db: float = 100.0) -> float:
    """PSNR in dB of sRGB-encoded, [0, 1]-clamped images; identical images give ``max_db``."""
    a, b = srgb_encode(x), srgb_encode(ref)
    if a.shape != b.shape:
        raise ValueError(f"psnr: shapes differ: {a.shape} vs {b.shape}")
    mse = float(np.mean((a - b) ** 2))
    if mse <= 10.0 ** (-max_db / 10.0):
        return max_db
    return float(-10.0 * np.log10(mse))


#: HDR-FLIP takes its exposure range from the reference; below about 2e-7 of peak luminance the range
#: it computes is reversed and flip-evaluator ends the process. ``flip`` refuses such black references.
FLIP_MIN_LUMINANCE = 1e-6


def luminance(linear: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance Y of linear RGB (last axis), as FLIP's colour transform computes it."""
    return np.asarray(linear, np.float64) @ np.array([0.2126, 0.7152, 0.0722])


def flip(x: np.ndarray, ref: np.ndarray) -> float:
    """Mean HDR-FLIP error between linear radiance images, computed by the flip-evaluator package.

    Raises ValueError for a reference whose peak luminance is below ``FLIP_MIN_LUMINANCE`` (black),
    where HDR-FLIP is undefined."""
    import flip_evaluator as flip_mod

    # Writable C-contiguous copies: flip-evaluator's binding rejects read-only arrays (e.g. views of JAX arrays).
    a = np.array(x, dtype=np.float32, order="C", copy=True)
    b = np.array(ref, dtype=np.float32, order="C", copy=True)
    if a.shape != b.shape:
        raise ValueError(f"flip: shapes differ: {a.shape} vs {b.shape}")
    if not float(np.max(luminance(b), initial=0.0)) >= FLIP_MIN_LUMINANCE:
        raise ValueError(f"flip: the reference is black (peak luminance below {FLIP_MIN_LUMINANCE:g}); HDR-FLIP is undefined")
    _, mean_err, _ = flip_mod.evaluate(b, a, "HDR")
    return float(mean_err)


def to_png_uint8(linear: np.ndarray) -> np.ndarray:
    """sRGB-encode and quantise a linear image for PNG output."""
    return (srgb_encode(linear) * 255.0 + 0.5).astype(np.uint8)
