"""Training data grown as more of its own views (``partition.grow_views=uniform``).

``rrf.realtime.data_growth`` aims new views at each starving leaf. This rule instead adds whole
lights of the training split's own draw: the views a larger ``data.train_lights`` gives, from the
same stream, so the grown split begins with the base split's views bit for bit and their cached
shards are linked, not traced again (``training_data.reuse_prefix_shards``). Uniform views feed
every leaf alike in proportion to what the views already see of it, so a scene whose leaves starve
all over (thin foliage, shelves of small objects) gets the data a uniformly larger training set
would have, and the noise stop decides where it splits.

A round, after a fit:

1. takes the starving leaves above their target (``data_growth.plan``'s rule: a leaf within its
   noise is never fed); none: the rounds end;
2. grows the data by the factor ``median(min_samples / child samples)`` over them, at most
   ``MAX_FACTOR`` (one doubling a round) and at least one more light;
3. admits what the data and time caps allow (``data_growth.budget_views``: the views, projected at
   the seconds per view measured so far, may take half of what ``partition.time_budget_s`` leaves),
   in whole lights;
4. loads or traces the grown split and resumes the fit from the model.

The rounds end when nothing above its target starves, a cap admits no light, or after
``data_growth.MAX_ROUNDS``; ``fit_report.data_growth`` records each round and why they stopped,
with ``mode: uniform``.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from rrf.realtime import data_growth

#: the most a round multiplies the training views by
MAX_FACTOR = 2.0


def growth_factor(child_samples: np.ndarray, min_samples: int) -> float:
    """How much more data the starving leaves ask for: the median of ``min_samples / child samples``
    (a child with no sample counts as one), clipped to [1, MAX_FACTOR]."""
    need = float(min_samples) / np.maximum(np.asarray(child_samples, np.float64), 1.0)
    return float(np.clip(np.median(need), 1.0, MAX_FACTOR)) if len(need) else 1.0


def grown_lights(lights: int, factor: float) -> int:
    """Training lights after growing ``lights`` by ``factor``: one more at least."""
    return max(int(lights) + 1, int(math.ceil(int(lights) * float(factor) - 1e-9)))


def grow(run: data_growth.GrowthRun, split_of, model, report: dict, train, X_train, fit_s: float,
         max_rounds: int = data_growth.MAX_ROUNDS):
    """Uniform growth rounds from a finished fit (module doc): (model, report, training split, its
    design matrix, record). ``split_of(spec)`` loads or traces the training split of a grown spec
    (its base shards linked first)."""
    spec, fit_cfg = run.spec, run.fit_cfg
    cameras = int(spec.cameras["train"])
    base_views = int(spec.lights["train"]) * cameras
    per_view_s = float(train.seconds) / max(base_views, 1)
    rounds, spent_s, added = [], float(fit_s), {"views": 0, "samples": 0, "seconds": 0.0}
    stopped = "round limit"
    for r in range(int(max_rounds)):
        ids, child = data_growth.starving_above_target(report, model.num_leaves)
        if not len(ids):
            stopped = "nothing starves"
            break
        lights_now = int(spec.lights["train"])
        factor = growth_factor(child, fit_cfg.min_samples)
        planned = (grown_lights(lights_now, factor) - lights_now) * cameras
        n, limit = data_growth.budget_views(run, planned, lights_now * cameras, spent_s, per_view_s)
        n = (n // cameras) * cameras
        if n <= 0:
            stopped = limit or "nothing admitted"
            break
        grown = dataclasses.replace(spec, lights={**spec.lights, "train": lights_now + n // cameras})
        rec, model, report, train, X_train, fit_round_s = _round(run, split_of, r, grown, lights_now * cameras, model,
                                                                 train, spent_s)
        rec.update(factor=factor, leaves_fed=int(len(ids)), median_child_samples=float(np.median(child)),
                   limit=limit)
        rounds.append(rec)
        spec = grown
        spent_s += rec["seconds"] + fit_round_s
        added = {"views": added["views"] + rec["views"], "samples": added["samples"] + rec["samples"],
                 "seconds": added["seconds"] + rec["seconds"]}
        per_view_s = rec["per_view_s"]
        if limit:
            stopped = limit
            break
    else:
        if not len(data_growth.starving_above_target(report, model.num_leaves)[0]):
            stopped = "nothing starves"
    record = {"mode": "uniform", "rounds": rounds, "stopped": stopped, "base_views": base_views, **added,
              "train_lights": int(spec.lights["train"]),
              "fit_s": float(sum(x["fit_s"] for x in rounds)),
              "budget": {"time_budget_s": fit_cfg.time_budget_s, "per_view_s": per_view_s,
                         "max_rounds": int(max_rounds), "max_factor": MAX_FACTOR},
              "starving_after": int((report.get("starving") or {}).get("count", 0))}
    return model, report, train, X_train, record


def _round(run, split_of, r: int, grown, views_before: int, model, train, spent_s: float):
    """One round: the grown split loaded or traced, the fit resumed with what the time cap leaves.
    (record, model, report, training split, design matrix, the resumed fit's seconds)."""
    fit_cfg = run.fit_cfg
    split = split_of(grown)
    X = run.design(split)
    budget = fit_cfg.time_budget_s
    t0 = time.perf_counter()
    left = None if budget is None else max(float(budget) - spent_s - float(split.fresh_seconds), 1e-6)
    fit_round = fit_cfg if budget is None else dataclasses.replace(fit_cfg, time_budget_s=left)
    model2, report2 = run.refit(model, fit_round, X, split.target)
    fit_round_s = time.perf_counter() - t0
    views = int(grown.lights["train"] * grown.cameras["train"])
    rec = {"round": r, "views": views - int(views_before), "train_lights": int(grown.lights["train"]),
           "samples": int(split.size - train.size), "seconds": float(split.seconds - train.seconds),
           "traced_s": float(split.fresh_seconds), "from_cache": bool(split.fresh_seconds == 0.0),
           "per_view_s": float(split.seconds) / max(views, 1),
           "leaves_before": int(model.num_leaves), "leaves_after": int(model2.num_leaves),
           "starving_after": int((report2.get("starving") or {}).get("count", 0)), "fit_s": float(fit_round_s)}
    return rec, model2, report2, split, X, fit_round_s
