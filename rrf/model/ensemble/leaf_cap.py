"""The adaptive fit's safety limits: how many leaves the machine can hold, and how deep a tree may grow.

The leaf count of a fit comes from the error and the noise (``rrf.model.ensemble.fit``); these limits
only keep a fit inside the machine. An explicit ``max_leaves`` / ``max_depth`` wins and is recorded
as such; left unset (None) they are derived here:

- memory: a round may train every leaf at once (a uniform split), so a leaf costs, in bytes, its
  padded training samples (inputs, targets and weights, float32) held three times (the host lists,
  the padded host block, the device copy), the per-sample activations of one Adam step (forward and
  backward through the hidden layers), its parameters with their gradient and two Adam moments, and
  its share of the index sets of the samples in its training box. The cap is the
  ``MEMORY_FRACTION`` of the memory available to the process (``MemAvailable`` of /proc/meminfo, else
  ``os.sysconf``) divided by that;
- depth: ``DERIVED_MAX_DEPTH``, far beyond any tree the memory cap admits: ``min_samples`` and the
  error end the branches first;
- time: with ``time_budget_s``, no round starts whose projected time (the leaves it would train
  times the fit's measured time per leaf-round) would end the fit past the budget; the leaves left
  stop with reason ``time_budget``.

Before any data is made, :func:`data_bytes_per_sample` and :func:`first_round_seconds` give the
estimates a run is refused on (``rrf.realtime.training.check_estimates``): the datasets must fit in
the memory the leaves leave (1 - ``MEMORY_FRACTION``), the leaves' cap in ``MEMORY_FRACTION``, and the
first round (one network on all its samples, which every fit trains) in the time budget.
"""
from __future__ import annotations

import os

from rrf.model import mlp

#: Share of the available memory a fit's leaves may take (the rest: datasets, the evaluation, the OS).
MEMORY_FRACTION = 0.5
#: The tree depth used when ``max_depth`` is not given (a safety bound, not a budget).
DERIVED_MAX_DEPTH = 32
#: Fewest leaves the memory cap allows (a machine too small for this fails elsewhere first).
MIN_CAP = 1
#: A float32 rate (FLOP/s) above one CPU's or GPU's: a fit time estimated at it is a lower bound.
ASSUMED_PEAK_FLOPS = 1e14


def available_memory_bytes() -> tuple[int, str]:
    """(bytes, source): the memory available to new allocations, from /proc/meminfo's MemAvailable
    where it exists, else the physical pages os.sysconf reports as available (or in total)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024, "/proc/meminfo MemAvailable"
    except OSError:
        pass
    page = os.sysconf("SC_PAGE_SIZE")
    for name in ("SC_AVPHYS_PAGES", "SC_PHYS_PAGES"):
        try:
            return int(os.sysconf(name)) * page, f"os.sysconf {name}"
        except (ValueError, OSError):
            continue
    raise RuntimeError("cannot tell the machine's memory (no /proc/meminfo, no os.sysconf pages)")


def memory_of(cfg) -> tuple[int, str]:
    """(bytes, source): the fit config's ``memory_bytes`` where set (backend.memory_gb), else
    :func:`available_memory_bytes`."""
    given = getattr(cfg, "memory_bytes", None)
    return (int(given), "backend.memory_gb") if given is not None else available_memory_bytes()


def bytes_per_leaf(in_dim: int, hidden, samples_per_leaf: int, members_per_leaf: float) -> dict:
    """The memory one leaf takes while a round trains it (module docstring), in bytes, by part."""
    hidden = tuple(int(h) for h in hidden)
    C = int(samples_per_leaf)
    P = mlp.num_params(int(in_dim), hidden)
    parts = {
        "samples": 3 * C * (int(in_dim) + 3 + 3) * 4,
        "activations": 3 * C * (sum(hidden) + 3) * 4,
        "parameters": 4 * P * 4 + 4 * (2 * int(in_dim) + 4),
        "member_indices": int(8 * members_per_leaf),
    }
    parts["total"] = sum(parts.values())
    return parts


def data_bytes_per_sample(in_dim: int, stored_width: int) -> int:
    """Host bytes of one training sample, at most: its stored attributes (``stored_width`` float32),
    the target and a second noise estimate (float32 x 3 each), its view, light and camera ids (int64)
    and its row of the design matrix (``in_dim`` float32)."""
    return 4 * (int(stored_width) + 6 + int(in_dim)) + 3 * 8


def first_round_seconds(optimizer: str, in_dim: int, hidden, samples: int, steps: int) -> float:
    """A lower bound on the first round's time (seconds): one network on ``samples`` samples for
    ``steps`` Adam steps (forward and backward: 3x a forward pass's multiply-adds) or LM iterations
    (the Jacobian products 2 C P^2 and a Cholesky P^3 / 3), at ``ASSUMED_PEAK_FLOPS``."""
    hidden = tuple(int(h) for h in hidden)
    sizes = [int(in_dim), *hidden, 3]
    forward = 2 * sum(a * b for a, b in zip(sizes[:-1], sizes[1:]))
    P = mlp.num_params(int(in_dim), hidden)
    per_step = 3 * forward * samples if optimizer == "adam" else 2 * samples * P * P + P ** 3 / 3
    return float(steps) * per_step / ASSUMED_PEAK_FLOPS


def leaf_limits(cfg, in_dim: int, hidden, num_train: int, samples_per_leaf: int, overlap_share: float,
                memory: tuple[int, str] | None = None) -> dict:
    """The fit's ``max_leaves`` and ``max_depth`` (explicit or derived) and how, for the record.

    ``cfg``: a FitConfig (its max_leaves, max_depth, time_budget_s); ``samples_per_leaf``: the padded
    samples a leaf trains on; ``overlap_share``: the factor by which the leaves' training boxes
    together hold more samples than the data ((1 + 2 overlap)^3 at most); ``memory``: (bytes,
    source), default :func:`memory_of` the config."""
    per_leaf = bytes_per_leaf(in_dim, hidden, samples_per_leaf, 0.0)
    avail, source = memory if memory is not None else memory_of(cfg)
    budget = MEMORY_FRACTION * avail
    # the index sets of all leaves hold about num_train * overlap_share indices in total
    shared = 8.0 * num_train * overlap_share
    mem_cap = max(MIN_CAP, int((budget - shared) // max(per_leaf["total"], 1)))
    memory_rec = {"available_bytes": int(avail), "source": source, "fraction": MEMORY_FRACTION,
                  "bytes_per_leaf": per_leaf, "member_index_bytes": int(shared), "cap": mem_cap}
    if cfg.max_leaves is None:
        leaves = {"value": mem_cap, "source": "derived", "rule": "memory", "memory": memory_rec}
    else:
        leaves = {"value": int(cfg.max_leaves), "source": "explicit", "memory": memory_rec}
    if cfg.max_depth is None:
        depth = {"value": DERIVED_MAX_DEPTH, "source": "derived", "rule": "safety bound beyond any budgeted tree"}
    else:
        depth = {"value": int(cfg.max_depth), "source": "explicit"}
    time_rec = {"budget_s": None if cfg.time_budget_s is None else float(cfg.time_budget_s)}
    return {"max_leaves": leaves, "max_depth": depth, "time": time_rec}


def time_admits(budget_s: float | None, elapsed_s: float, per_leaf_round_s: float, leaves: int) -> int:
    """How many of ``leaves`` leaf trainings fit in what is left of ``budget_s`` at the measured
    ``per_leaf_round_s`` (all when there is no budget)."""
    if budget_s is None or per_leaf_round_s <= 0:
        return int(leaves)
    left = float(budget_s) - float(elapsed_s)
    return max(0, min(int(leaves), int(left // per_leaf_round_s)))


def record(limits: dict, reasons: list[str], limit_reasons, per_leaf_round_s: float, elapsed_s: float) -> dict:
    """The run record of the limits (:func:`leaf_limits`) after a fit whose leaves stopped for
    ``reasons``: with the measured ``per_leaf_round_s`` and ``elapsed_s``, ``limited_by`` (count per
    limit among ``limit_reasons`` that stopped leaves still above the target) and ``stopped_because``
    (one line)."""
    rec = {k: dict(v) for k, v in limits.items()}
    rec["time"].update(per_leaf_round_s=float(per_leaf_round_s), elapsed_s=float(elapsed_s))
    limited = {r: reasons.count(r) for r in limit_reasons if r in reasons}
    words = []
    for r, n in limited.items():
        what = f"{r} {limits[r]['value']} ({limits[r]['source']})" if r in ("max_leaves", "max_depth") else r
        words.append(f"{n} leaves above target stopped by {what}")
    rec["stopped_because"] = "; ".join(words) or "every leaf met the error threshold or its noise floor"
    rec["limited_by"] = limited
    return rec
