"""Summaries of measured values: the median/min/max summary (``frames.timing.summarize``), reading one
back, means that skip missing values, the Pareto front and the log-log power-law fit."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from frames.timing import flat_summary, summarize

__all__ = ["flat_summary", "loglog_fit", "mean_defined", "num", "pareto_front", "summarize", "triple"]


def num(v, default=float("nan")) -> float:
    """A float from a table cell or record value (None, '', other strings -> ``default``)."""
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, (int, float)):
        return float(v)
    try:
        return float(v)
    except (TypeError, ValueError):
        return default


def triple(d) -> tuple[float, float, float]:
    """(median, min, max) of a summary dict, or (v, v, v) of a plain number."""
    if isinstance(d, dict):
        return num(d.get("median")), num(d.get("min")), num(d.get("max"))
    return num(d), num(d), num(d)


def mean_defined(values) -> float | None:
    """Mean of the values that are not None; None if there are none."""
    vals = [v for v in values if v is not None]
    return float(sum(vals) / len(vals)) if vals else None


def pareto_front(xs: Sequence[float], ys: Sequence[float]) -> list[int]:
    """Indices of the points not dominated when both x and y are minimised, by increasing x."""
    pts = [(num(x), num(y), i) for i, (x, y) in enumerate(zip(xs, ys))]
    pts = sorted((p for p in pts if math.isfinite(p[0]) and math.isfinite(p[1])), key=lambda p: (p[0], p[1]))
    front, best = [], float("inf")
    for x, y, i in pts:
        if y < best:
            front.append(i)
            best = y
    return front


def loglog_fit(xs: Sequence[float], ys: Sequence[float]) -> dict:
    """y ~ c x^p by least squares on log-log: {exponent p, coef c, r2, n} (positive points only)."""
    x = np.array([num(v) for v in xs], np.float64)
    y = np.array([num(v) for v in ys], np.float64)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if ok.sum() < 2 or np.ptp(np.log(x[ok])) == 0:
        return {"exponent": None, "coef": None, "r2": None, "n": int(ok.sum())}
    lx, ly = np.log(x[ok]), np.log(y[ok])
    p, lc = np.polyfit(lx, ly, 1)
    res = ly - (p * lx + lc)
    tot = ly - ly.mean()
    r2 = 1.0 - float(res @ res) / float(tot @ tot) if float(tot @ tot) > 0 else 1.0
    return {"exponent": float(p), "coef": float(np.exp(lc)), "r2": r2, "n": int(ok.sum())}
