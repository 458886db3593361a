"""Timing: the one timer and summary (``frames.timing``, re-exported here), interleaved rounds over
several tasks, and FLOP rates from a seconds summary."""
from __future__ import annotations

from typing import Callable, Mapping

from frames.timing import flat_summary, summarize, time_calls

__all__ = ["flat_summary", "interleaved", "rate", "summarize", "time_calls"]


def interleaved(tasks: Mapping[object, Callable[[int], object]], repeats: int) -> dict:
    """Run every task once as a warm-up (round -1), then ``repeats`` rounds of all tasks, the order
    rotated by one each round, so the load of other processes falls on all of them alike. A task is
    called with its round number and returns its measurement. {name: [result per timed round]}."""
    names = list(tasks)
    for n in names:
        tasks[n](-1)
    out = {n: [] for n in names}
    for r in range(max(1, int(repeats))):
        k = r % len(names)
        for n in names[k:] + names[:k]:
            out[n].append(tasks[n](r))
    return out


def rate(flops: float, seconds: dict) -> dict:
    """GFLOP/s summary from a seconds summary: median rate at the median time, min at the max time;
    ``per_cpu_s``: GFLOP per second of process CPU time (median), when the summary has it."""
    out = {"median": flops / seconds["median"] / 1e9, "min": flops / seconds["max"] / 1e9,
           "max": flops / seconds["min"] / 1e9}
    if "cpu" in seconds and seconds["cpu"]["median"] > 0:
        out["per_cpu_s"] = flops / seconds["cpu"]["median"] / 1e9
    return out
