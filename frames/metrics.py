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


def flip(x: np.ndarray, ref: np.ndarray) -> float:
    """Mean HDR-FLIP error between linear radiance images, computed by the flip-evaluator package."""
    import flip_evaluator as flip_mod

    # Writable C-contiguous copies: flip-evaluator's binding rejects read-only arrays (e.g. views of JAX arrays).
    a = np.array(x, dtype=np.float32, order="C", copy=True)
    b = np.array(ref, dtype=np.float32, order="C", copy=True)
    if a.shape != b.shape:
        raise ValueError(f"flip: shapes differ: {a.shape} vs {b.shape}")
    _, mean_err, _ = flip_mod.evaluate(b, a, "HDR")
    return float(mean_err)


def to_png_uint8(linear: np.ndarray) -> np.ndarray:
    """sRGB-encode and quantise a linear image for PNG output."""
    return (srgb_encode(linear) * 255.0 + 0.5).astype(np.uint8)
