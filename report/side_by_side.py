"""The comparison picture: frame, reference and the per-pixel relMSE map side by side, with a colour bar.

Both images are tone-mapped as every PNG of the project (``frames.metrics.to_png_uint8``) and enlarged
by a whole factor (nearest neighbour) to at least ``MIN_PANEL`` pixels high, so each picture pixel is
one frame pixel repeated. The error map is ``frames.metrics.relmse_map`` of the R, G, B radiance (mean
over channels) on a fixed log scale, ``ERROR_RANGE``, so pictures of different runs read alike; values
outside it take the end colours.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from frames.metrics import relmse_map, to_png_uint8
from report.figures import pyplot, save_figure

#: Per-pixel relMSE shown from the first colour (and below) to the last (and above).
ERROR_RANGE = (1e-4, 1.0)
ERROR_COLORMAP = "magma"
MIN_PANEL = 256  # px: small frames are enlarged to at least this height
_DPI = 100
_MARGIN, _TITLE, _BAR, _BAR_LABELS = 8, 22, 14, 52  # px


class Layout(NamedTuple):
    """Pixel geometry of the picture: its size, the enlargement, and each panel's (x0, y0) from the top left."""

    width: int
    height: int
    scale: int
    panel: tuple[int, int]  # (height, width) of one panel
    origins: tuple[tuple[int, int], ...]  # frame, reference, error map
    bar: tuple[int, int, int, int]  # colour bar: x0, y0, width, height


def layout(height: int, width: int) -> Layout:
    """The picture's geometry for (height, width) frames."""
    s = max(1, math.ceil(MIN_PANEL / height))
    ph, pw = height * s, width * s
    xs = [_MARGIN + k * (pw + _MARGIN) for k in range(3)]
    bar_x = xs[2] + pw + _MARGIN
    return Layout(width=bar_x + _BAR + _BAR_LABELS, height=_TITLE + ph + _MARGIN, scale=s, panel=(ph, pw),
                  origins=tuple((x, _TITLE) for x in xs), bar=(bar_x, _TITLE, _BAR, ph))


def _axes(fig, lay: Layout, x0: int, y0: int, w: int, h: int):
    """Axes covering the picture's pixels [x0, x0 + w) x [y0, y0 + h) (y from the top)."""
    return fig.add_axes((x0 / lay.width, 1.0 - (y0 + h) / lay.height, w / lay.width, h / lay.height))


def _fit(text: str, width_px: int) -> str:
    """``text`` shortened from the left to about what fits ``width_px`` at the titles' size."""
    n = max(8, width_px // 6)
    return text if len(text) <= n else "..." + text[-(n - 3):]


def save_side_by_side(path: str | Path, x: np.ndarray, ref: np.ndarray, titles: tuple[str, str] = ("A", "REF")) -> dict:
    """Write the picture of linear radiance ``x`` against ``ref`` (both (H, W, 3)) to ``path`` (PNG,
    atomic); returns what it shows: size, enlargement, and the error map's metric, scale and range."""
    from matplotlib.colors import LogNorm

    x, ref = np.asarray(x), np.asarray(ref)
    if x.shape != ref.shape or x.ndim != 3 or x.shape[-1] != 3:
        raise ValueError(f"side by side: need two (H, W, 3) images of one size, got {x.shape} and {ref.shape}")
    lay = layout(*x.shape[:2])
    lo, hi = ERROR_RANGE
    err = np.clip(relmse_map(x, ref), lo, hi)
    big = lambda img: np.repeat(np.repeat(img, lay.scale, 0), lay.scale, 1)  # noqa: E731
    plt = pyplot()
    fig = plt.figure(figsize=(lay.width / _DPI, lay.height / _DPI), dpi=_DPI, facecolor="white")
    ph, pw = lay.panel
    labels = (*titles, f"relMSE per pixel, log scale {lo:g} to {hi:g}")
    for (x0, y0), img, label in zip(lay.origins, (to_png_uint8(x), to_png_uint8(ref), err), labels):
        ax = _axes(fig, lay, x0, y0, pw, ph)
        kw = dict(cmap=ERROR_COLORMAP, norm=LogNorm(lo, hi)) if img is err else {}
        im = ax.imshow(big(img), interpolation="nearest", resample=False, aspect="auto", **kw)
        ax.set_axis_off()
        fig.text((x0 + 1) / lay.width, 1.0 - (_TITLE - 6) / lay.height, _fit(label, pw), fontsize=7.5,
                 va="baseline", ha="left")
    bar = fig.colorbar(im, cax=_axes(fig, lay, *lay.bar))
    bar.ax.tick_params(labelsize=7)
    save_figure(fig, path, dpi=_DPI, tight=False)
    return {"width": lay.width, "height": lay.height, "scale": lay.scale,
            "panels": [*titles, "error map"],
            "error_map": {"metric": "per-pixel relMSE of R, G, B (frames.metrics.relmse_map)", "scale": "log",
                          "range": [lo, hi], "colormap": ERROR_COLORMAP}}


def save_comparison(path: str | Path, x: np.ndarray, ref: np.ndarray, record: dict) -> dict:
    """The picture at ``path`` (titles from ``record['a']`` and ``record['ref']``) and ``path.json``
    with ``record`` and the picture's description under ``picture``; neither is left if either fails.
    Returns the JSON's content."""
    from frames.atomic import write_json_atomic

    path = Path(path)
    picture = save_side_by_side(path, x, ref, (f"A: {record.get('a', 'A')}", f"REF: {record.get('ref', 'REF')}"))
    full = {**record, "picture": picture}
    try:
        write_json_atomic(f"{path}.json", full)
    except BaseException:
        path.unlink(missing_ok=True)
        raise
    return full
