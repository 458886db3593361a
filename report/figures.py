"""Figures: pyplot on the headless backend, the one figure saver (PNG, atomic), the PNG image writer,
log axes with readable labels, and a Pareto-front step line."""
from __future__ import annotations

import sys
from pathlib import Path

from report.summary import pareto_front


def pyplot():
    """matplotlib.pyplot, on the Agg backend unless pyplot was already imported (a notebook)."""
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | Path, dpi: int = 110, tight: bool = True, close: bool = True) -> str:
    """Write ``fig`` as a PNG atomically (folders made as needed), close it; returns the path."""
    from frames.atomic import write_atomic

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    kw = {"bbox_inches": "tight"} if tight else {}
    write_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi, **kw), suffix=".png")
    if close:
        pyplot().close(fig)
    return str(path)


def log_axes(ax, x: bool = True, y: bool = True) -> None:
    """Log scales with plain major labels (1, 10, 100, 0.1; 10k, 1M) and minor labels at 2, 3 and
    5 x 10^k only (readable when an axis spans less than a decade)."""
    from matplotlib.ticker import FuncFormatter

    def short(v):
        return f"{v / 1e6:g}M" if v >= 1e6 else f"{v / 1e3:g}k" if v >= 1e4 else f"{v:g}"

    fmt = FuncFormatter(lambda v, _: short(v))
    minor = FuncFormatter(lambda v, _: short(v) if v > 0 and f"{v:.0e}"[0] in "235" else "")
    for on, axis, setter in ((x, ax.xaxis, ax.set_xscale), (y, ax.yaxis, ax.set_yscale)):
        if on:
            setter("log")
            axis.set_major_formatter(fmt)
            axis.set_minor_formatter(minor)
            axis.set_tick_params(which="minor", labelsize=6)


def draw_front(ax, pts, **kw) -> list[int]:
    """Step line through the Pareto-optimal points of [(x, y), ...] (both minimised); their indices."""
    idx = pareto_front([p[0] for p in pts], [p[1] for p in pts])
    if idx:
        ax.step([pts[i][0] for i in idx], [pts[i][1] for i in idx], where="post", **kw)
    return idx


def save_png(path: str | Path, img_uint8) -> str:
    """Write an (H, W, 3) uint8 image as a PNG atomically (``frames.preview.write_png``); returns the path."""
    from frames.preview import write_png

    return str(write_png(path, img_uint8))
