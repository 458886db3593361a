"""The one timer and the one timing summary (docs/design.md, Metrics: the median of several runs after a
warm-up, with min and max; never a single run).

They sit in this bottom layer because the renderer (``rrf``), the reprojection harness
(``reproject.evaluate``) and the benchmark library (``bench``) all time things the same way.
"""
from __future__ import annotations

import time
from typing import Callable, Sequence


def summarize(values: Sequence[float]) -> dict:
    """{'median', 'min', 'max', 'n'} of a non-empty list of numbers (same units as the values)."""
    v = sorted(float(x) for x in values)
    if not v:
        raise ValueError("summarize: no values")
    n = len(v)
    median = v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])
    return {"median": median, "min": v[0], "max": v[-1], "n": n}


def flat_summary(values: Sequence[float], key: str = "ms") -> dict:
    """The summary as flat row columns: {key: median, key_min: min, key_max: max}."""
    s = summarize(values)
    return {key: s["median"], f"{key}_min": s["min"], f"{key}_max": s["max"]}


def time_calls(fn: Callable[[], object], repeats: int, warmup: int = 1) -> tuple[dict, object]:
    """Seconds per call of ``fn``, which must block until its result is ready (LLVM and XLA run
    asynchronously: end it on a host copy or ``block_until_ready``): ``warmup`` untimed calls, then
    ``repeats`` (at least 1) timed ones. Returns (summary of wall seconds with 'values' (each run)
    and 'cpu' (summary of process CPU seconds, all threads: far less noisy on a shared machine),
    the last result)."""
    out = None
    for _ in range(max(0, int(warmup))):
        out = fn()
    wall, cpu = [], []
    for _ in range(max(1, int(repeats))):
        c0 = time.process_time()
        t0 = time.perf_counter()
        out = fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return {**summarize(wall), "values": wall, "cpu": summarize(cpu)}, out
