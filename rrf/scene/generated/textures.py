"""Procedural textures of the generated scenes as (H, W, 3) linear RGB arrays in [0, 1]."""
from __future__ import annotations

import numpy as np


def _smooth_noise(rng: np.random.Generator, size: int, cells: int) -> np.ndarray:
    """(size, size) value noise in [0, 1]: a (cells, cells) random grid, bilinearly interpolated and
    wrapped (the texture tiles)."""
    grid = rng.random((cells, cells))
    t = np.arange(size) * cells / size
    i0 = np.floor(t).astype(int)
    f = t - i0
    f = f * f * (3 - 2 * f)
    i1 = (i0 + 1) % cells
    rows = grid[i0] * (1 - f)[:, None] + grid[i1] * f[:, None]
    return rows[:, i0] * (1 - f)[None] + rows[:, i1] * f[None]


def wood(seed: int, size: int = 256, light=(0.55, 0.36, 0.2), dark=(0.3, 0.17, 0.08), planks: int = 4) -> np.ndarray:
    """Wood planks along u: grain rings distorted by noise, a darker seam between planks."""
    rng = np.random.default_rng(seed)
    n = _smooth_noise(rng, size, 8) + 0.5 * _smooth_noise(rng, size, 32)
    v = np.arange(size)[:, None] / size
    grain = 0.5 + 0.5 * np.sin(2 * np.pi * (v * 24 + 2.5 * n))
    plank = (v * planks) % 1.0
    seam = np.clip(np.minimum(plank, 1 - plank) * size / planks / 1.5, 0.0, 1.0)
    shade = rng.uniform(0.85, 1.0, planks)[np.minimum((v * planks).astype(int), planks - 1)]
    t = (grain * seam * shade)[..., None]
    return np.asarray(dark) + (np.asarray(light) - np.asarray(dark)) * t


def tiles(seed: int, size: int = 256, count: int = 8, colour=(0.8, 0.8, 0.75), grout=(0.35, 0.33, 0.3)) -> np.ndarray:
    """Square tiles, ``count`` per side, each a slightly different shade, with grout lines."""
    rng = np.random.default_rng(seed)
    x = np.arange(size) * count / size
    cell = np.floor(x).astype(int)
    shade = rng.uniform(0.85, 1.05, (count, count))[cell[:, None], cell[None]]
    frac = x - cell
    line = np.minimum(frac, 1 - frac) * size / count
    in_tile = ((line[:, None] > 1.5) & (line[None] > 1.5))[..., None]
    return np.where(in_tile, np.asarray(colour) * shade[..., None], np.asarray(grout))


def marble(seed: int, size: int = 256, base=(0.85, 0.84, 0.8), vein=(0.35, 0.35, 0.38)) -> np.ndarray:
    """Light stone with dark veins (a turbulent sine)."""
    rng = np.random.default_rng(seed)
    n = _smooth_noise(rng, size, 4) + 0.5 * _smooth_noise(rng, size, 16) + 0.25 * _smooth_noise(rng, size, 64)
    u = np.arange(size)[None, :] / size
    t = np.abs(np.sin(2 * np.pi * (u * 3 + 1.8 * n))) ** 0.3
    return np.asarray(vein) + (np.asarray(base) - np.asarray(vein)) * t[..., None]
