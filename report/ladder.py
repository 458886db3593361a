"""The one equal-error ladder: a renderer at a ladder of sample counts (spp) against a reference, and
the time (or spp) at which it reaches a target error.

Renderer-neutral: the ladder takes a callback ``render(spp, round) -> image`` (a numpy array of the
reference's shape, in host memory, so the timer stops after the work is done); ``bench.rrf`` passes
Mitsuba's path tracer.
"""
from __future__ import annotations

import time
from typing import Callable, Sequence

import numpy as np

from frames import metrics
from frames.timing import summarize


def spp_ladder(render: Callable[[int, int], np.ndarray], reference: np.ndarray, spps: Sequence[int], repeats: int,
               stop_below: float | None = None, min_spp: int = 1, keep: np.ndarray | None = None) -> list[dict]:
    """Per spp: ``repeats`` renders (round r = 0..), their wall seconds (median/min/max summary) and
    relMSE against ``reference`` (median, min, max; ``relmse_kept``: median over the pixels where
    ``keep``, a mask of the reference's pixel shape). Stops after the first spp >= ``min_spp`` whose
    median relMSE is below ``stop_below``."""
    rows = []
    for spp in spps:
        ts, errs, kept = [], [], []
        for r in range(max(1, int(repeats))):
            t0 = time.perf_counter()
            img = render(int(spp), r)
            ts.append(time.perf_counter() - t0)
            errs.append(metrics.relmse(img, reference))
            if keep is not None:
                kept.append(metrics.relmse(img[keep], reference[keep]))
        rows.append({"spp": int(spp), "seconds": summarize(ts), "relmse": float(np.median(errs)),
                     "relmse_min": float(min(errs)), "relmse_max": float(max(errs))})
        if keep is not None:
            rows[-1]["relmse_kept"] = float(np.median(kept))
        if stop_below is not None and spp >= min_spp and rows[-1]["relmse"] < stop_below:
            break
    return rows


def time_at_error(rows: list[dict], target: float, extrapolate_below: bool = True) -> dict:
    """Time and spp for relMSE ``target`` from ladder rows: log-log interpolation between the
    bracketing rungs (median times); above the ladder relMSE ~ 1/spp and time ~ spp are
    extrapolated; below its first rung likewise, or (``extrapolate_below=False``) the first rung's
    own time and spp. ``how`` says which."""
    err = np.array([r["relmse"] for r in rows], np.float64)
    sec = np.array([r["seconds"]["median"] for r in rows], np.float64)
    spp = np.array([r["spp"] for r in rows], np.float64)
    if err[-1] > target:
        f = err[-1] / max(target, 1e-30)
        return {"seconds": float(sec[-1] * f), "spp": float(spp[-1] * f), "how": "extrapolated above the ladder"}
    if err[0] <= target:
        if not extrapolate_below:
            return {"seconds": float(sec[0]), "spp": float(spp[0]), "how": "reached at the first rung"}
        f = err[0] / max(target, 1e-30)
        return {"seconds": float(sec[0] * f), "spp": float(spp[0] * f), "how": "extrapolated below the ladder"}
    i = int(np.argmax(err <= target))
    le = np.log(err[i - 1 : i + 1])
    w = (np.log(target) - le[0]) / (le[1] - le[0])
    ls, lp = np.log(sec[i - 1 : i + 1]), np.log(spp[i - 1 : i + 1])
    return {"seconds": float(np.exp(ls[0] + w * (ls[1] - ls[0]))), "spp": float(np.exp(lp[0] + w * (lp[1] - lp[0]))),
            "how": "interpolated"}


def equal_error_fit(rows: list[dict], target_measured: float, reference_spp: int, min_spp_for_rate: int = 4,
                    key: str = "relmse") -> dict:
    """Equal-error cost from the ladder, accounting for the reference's own noise.

    An unbiased path tracer at s spp has relMSE ~ a / s against the truth; against a reference of R spp
    (the same estimator, independent seed) it measures a (1/s + 1/R). ``a`` is the median over the
    ladder of measured / (1/s + 1/R). The measured error of the method compared, minus the reference
    noise a / R, is its true error e; path tracing needs a / e spp, at the ladder's median seconds per
    spp (rungs with spp >= ``min_spp_for_rate``, where per-launch overheads are amortised)."""
    spp = np.array([r["spp"] for r in rows], np.float64)
    err = np.array([r[key] for r in rows], np.float64)
    sec = np.array([r["seconds"]["median"] for r in rows], np.float64)
    R = float(reference_spp)
    a = float(np.median(err / (1.0 / spp + 1.0 / R)))
    noise = a / R
    true = target_measured - noise
    use = spp >= min(min_spp_for_rate, spp.max())
    per_spp = float(np.median(sec[use] / spp[use]))
    if true <= 0:
        return {"a": a, "reference_noise": noise, "rrf_true_relmse": true, "spp": float("inf"),
                "seconds": float("inf"), "seconds_per_spp": per_spp,
                "note": "RRF error not above the reference noise: need a higher-spp reference"}
    need = a / true
    return {"a": a, "reference_noise": noise, "rrf_true_relmse": true, "spp": need, "seconds": need * per_spp,
            "seconds_per_spp": per_spp, "extrapolated": bool(need > spp.max()),
            "fit_residual_max": float(np.max(np.abs(np.log(err / (a * (1.0 / spp + 1.0 / R))))))}
