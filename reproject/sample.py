"""Texture lookups of (H, W, C) buffers at continuous screen positions.

Conventions (docs/design.md, Contracts): pixel (row i, col j) has its centre at screen position
(x, y) = (j + 0.5, i + 0.5), x to the right, y down, in pixels. Positions are arrays of shape
(..., 2) holding (x, y). Lookups clamp to the edge texel (clamp-to-edge); ``inside_screen`` says
whether a position lies on the screen, 0 <= x < W and 0 <= y < H.

Which lookup where (used by search.py, blend.py):
- flow xy and colour: ``bilinear``. The fixed-point search needs a continuous flow field, and
  bilinear colour reproduces sub-pixel motion (exact for images linear in x, y).
- depth and flow z: ``nearest``. Depth is +inf on background, and interpolating across a depth
  edge invents surfaces in mid-air; nearest never mixes texels and never forms inf * 0 = NaN.

Every lookup is finite for any finite or infinite position (positions are clamped before they
are turned into indices); a NaN position is not allowed.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import lax


def pixel_centers(height: int, width: int, dtype=jnp.float32) -> jnp.ndarray:
    """(H, W, 2) array of the screen positions (x, y) = (j + 0.5, i + 0.5) of all pixel centres."""
    y, x = jnp.meshgrid(jnp.arange(height, dtype=dtype) + 0.5, jnp.arange(width, dtype=dtype) + 0.5, indexing="ij")
    return jnp.stack([x, y], axis=-1)


def inside_screen(pos: jnp.ndarray, height: int, width: int) -> jnp.ndarray:
    """Boolean (...) array: position (x, y) lies on the screen, 0 <= x < W and 0 <= y < H."""
    x, y = pos[..., 0], pos[..., 1]
    return (x >= 0) & (x < width) & (y >= 0) & (y < height)


def _as_hwc(buf: jnp.ndarray) -> tuple[jnp.ndarray, bool]:
    if buf.ndim == 2:
        return buf[..., None], True
    if buf.ndim != 3:
        raise ValueError(f"lookup: buffer must be (H, W) or (H, W, C), got shape {buf.shape}")
    return buf, False


def nearest_flat(flat: jnp.ndarray, height: int, width: int, pos: jnp.ndarray, offset=0) -> jnp.ndarray:
    """``nearest`` on a flattened (rows, C) buffer holding an (height, width) image from row ``offset`` on
    (an int or an int array broadcasting with ``pos[..., 0]``: several images stacked in one buffer)."""
    h, w = height, width
    # Clamp in float first so that huge or infinite positions never overflow the integer cast.
    j = jnp.clip(jnp.floor(jnp.clip(pos[..., 0], -1.0, w + 1.0)), 0, w - 1).astype(jnp.int32)
    i = jnp.clip(jnp.floor(jnp.clip(pos[..., 1], -1.0, h + 1.0)), 0, h - 1).astype(jnp.int32)
    return flat[offset + i * w + j]


def nearest(buf: jnp.ndarray, pos: jnp.ndarray) -> jnp.ndarray:
    """Value of the texel containing ``pos`` (clamped to the edge). buf (H, W[, C]) -> (...[, C])."""
    b, squeeze = _as_hwc(buf)
    h, w, c = b.shape
    out = nearest_flat(b.reshape(h * w, c), h, w, pos)
    return out[..., 0] if squeeze else out


class Corners(NamedTuple):
    """The four texels around a position as flat indices (k00 top-left, k01 top-right, k10, k11) and the
    bilinear weights fu, fv (...); the nearest texel is one of them: right where fu >= 0.5, down where
    fv >= 0.5 (``nearest`` exactly, clamping included)."""

    k00: jnp.ndarray
    k01: jnp.ndarray
    k10: jnp.ndarray
    k11: jnp.ndarray
    fu: jnp.ndarray
    fv: jnp.ndarray


def corners(height: int, width: int, pos: jnp.ndarray, offset=0) -> Corners:
    """Texel corners of ``bilinear`` at ``pos`` for an (height, width) image starting at flat row ``offset``
    (the clamped window of :func:`window`, as flat indices)."""
    win = window(height, width, pos)
    j1 = jnp.minimum(win.j0 + 1, width - 1)
    i1 = jnp.minimum(win.i0 + 1, height - 1)
    r0, r1 = offset + win.i0 * width, offset + i1 * width
    return Corners(r0 + win.j0, r0 + j1, r1 + win.j0, r1 + j1, win.fu, win.fv)


def lerp2(t00, t01, t10, t11, fu, fv):
    """Bilinear weighting of four corner values (..., C) with weights fu, fv (...)."""
    fu, fv = fu[..., None], fv[..., None]
    top = (1.0 - fu) * t00 + fu * t01
    bot = (1.0 - fu) * t10 + fu * t11
    return (1.0 - fv) * top + fv * bot


def bilinear_flat(flat: jnp.ndarray, height: int, width: int, pos: jnp.ndarray, offset=0) -> jnp.ndarray:
    """``bilinear`` on a flattened (rows, C) buffer (see ``nearest_flat`` for ``offset``) -> (..., C)."""
    c = corners(height, width, pos, offset)
    return lerp2(flat[c.k00], flat[c.k01], flat[c.k10], flat[c.k11], c.fu, c.fv)


def bilinear(buf: jnp.ndarray, pos: jnp.ndarray) -> jnp.ndarray:
    """Bilinear interpolation of texel centres at ``pos``, clamp-to-edge. buf (H, W[, C]) -> (...[, C]).

    At a pixel centre the result is that texel exactly (the other three weights are 0). The buffer
    must be finite (an inf texel would give inf * 0 = NaN); use ``nearest`` for depth.
    """
    b, squeeze = _as_hwc(buf)
    h, w, c = b.shape
    out = bilinear_flat(b.reshape(h * w, c), h, w, pos)
    return out[..., 0] if squeeze else out


# --- Window lookups (reproject.kernel): one gather of the 2 x 2 texels around a position. ---
# On XLA's CPU backend one (2, 2, C) window gather of an (H, W, C) image costs about half of the four
# row gathers of ``bilinear_flat`` inside the search loop, and one set of corner indices serves several images. The images must be at least 2 x 2 (``window_image``).

class Window(NamedTuple):
    """Top-left texel (row i0, column j0) of the 2 x 2 window around a position and the bilinear weights
    fu, fv (clamped so the window lies on an image of at least 2 x 2; ``corners`` is its flat form)."""

    i0: jnp.ndarray  # (...) int32 row, offset rows included
    j0: jnp.ndarray  # (...) int32 column
    fu: jnp.ndarray
    fv: jnp.ndarray


def window_image(img: jnp.ndarray) -> jnp.ndarray:
    """(H, W, C) image padded by edge replication to at least 2 x 2 (the window gathers' one requirement;
    clamped weights never read the copies with non-zero weight)."""
    h, w = img.shape[:2]
    if h >= 2 and w >= 2:
        return img
    return jnp.pad(img, ((0, max(0, 2 - h)), (0, max(0, 2 - w)), (0, 0)), mode="edge")


def window(height: int, width: int, pos: jnp.ndarray, row_offset=0) -> Window:
    """The window of ``bilinear`` at ``pos`` in an (height, width) image whose row 0 sits at row
    ``row_offset`` of the gathered buffer (an int or an int array broadcasting with ``pos[..., 0]``)."""
    h, w = height, width
    # Texel coordinates: texel centre (j, i) sits at u = x - 0.5 = j, v = y - 0.5 = i.
    u = jnp.clip(pos[..., 0] - 0.5, 0.0, w - 1.0)
    v = jnp.clip(pos[..., 1] - 0.5, 0.0, h - 1.0)
    j0f = jnp.clip(jnp.floor(u), 0.0, max(w - 2, 0))
    i0f = jnp.clip(jnp.floor(v), 0.0, max(h - 2, 0))
    return Window(row_offset + i0f.astype(jnp.int32), j0f.astype(jnp.int32), u - j0f, v - i0f)


def window_lerp(img: jnp.ndarray, win: Window) -> jnp.ndarray:
    """``bilinear`` of ``img`` (rows, W, C) (``window_image``) over ``win``: one window gather -> (..., C).
    The gather clamps its start indices (XLA's CLIP mode: memory-safe for any index, and no slower than
    promising in-bounds indices)."""
    c = img.shape[-1]
    idx = jnp.stack([win.i0, win.j0], -1)
    dn = lax.GatherDimensionNumbers(offset_dims=(idx.ndim - 1, idx.ndim, idx.ndim + 1), collapsed_slice_dims=(),
                                    start_index_map=(0, 1))
    t = lax.gather(img, idx, dn, (2, 2, c), mode=lax.GatherScatterMode.CLIP)
    return lerp2(t[..., 0, 0, :], t[..., 0, 1, :], t[..., 1, 0, :], t[..., 1, 1, :], win.fu, win.fv)


def window_nearest_index(width: int, win: Window) -> jnp.ndarray:
    """Flat index (row * width + column) of the texel ``nearest`` reads at the window's position: the
    corner right where fu >= 0.5, down where fv >= 0.5 (clamping included)."""
    return (win.i0 + (win.fv >= 0.5)) * width + win.j0 + (win.fu >= 0.5)
