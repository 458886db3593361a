"""Training data that follows the tree: views aimed at starving leaves in rounds, the fit resumed after each.

A starving leaf is above its error target and cannot split because a child would hold fewer than
``partition.min_samples`` training samples (``fit_report.starving``: the fit's count in the
child's grown box). Above its target means above the error threshold and outside its noise
(``fit_report.leaf.within_noise``): a leaf within its noise is never fed, and with
``partition.holdout_share`` > 0 that holds for the leaves with too few validation samples too
(rrf.model.ensemble.leaf_errors), so the rounds end when nothing above its target starves. With ``partition.grow_data=true`` each round

1. takes the fit's starving leaves, less those an earlier round fed without adding a sample to the
   aimed child (no surface there that a view from the camera box sees: ``unfed``);
2. sizes each leaf's views to its deficit, ``ceil((min_samples - child samples) / yield)`` within
   1..``MAX_VIEWS_PER_LEAF``; ``yield`` is the samples one aimed view put in that leaf's aimed child
   in an earlier round, else ``FIRST_YIELD`` of a view's pixels;
3. admits what the budget allows (:func:`admitted`): the data cap (``check_estimates`` of the grown
   data) and the time cap: a round's views may take half of what ``partition.time_budget_s`` leaves
   after the fit, the resumed fits and the views so far (projected at the seconds per view measured
   so far, and their trace ended at that deadline), the resumed fit the rest; cut, the worst leaves
   (largest error) keep their views;
4. aims the views at each leaf's smaller child (``rrf.realtime.starving``; SeedSequence
   ``[seed, STREAM, round]``), traces them (each view kept in the dataset's cache folder, so a rerun
   traces none again), appends them to the training split and resumes the fit from the model.

Rounds end when nothing starves, no starving leaf can be fed, a cap is reached or after
``MAX_ROUNDS``; ``fit_report.data_growth`` records every round (views, samples, leaves fed, split,
left starving) and why it stopped. ``partition.starving_views = k`` is one round of k views per
starving leaf, bounded by the caps alone (``fit_report.views_added``).
"""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

from rrf.realtime import starving

#: first guess of the samples an aimed view puts in its child box, as a fraction of its pixels
FIRST_YIELD = 1.0 / 8.0
#: most views one leaf gets in a round (a leaf its views barely reach does not take the budget)
MAX_VIEWS_PER_LEAF = 16
#: most growth rounds (a safety bound; the caps and the starving count end the rounds first)
MAX_ROUNDS = 8
#: the folder of the added views in a dataset's cache folder
CACHE_FOLDER = "grown"


class GrowthRun(NamedTuple):
    """What the rounds need of the run: its scene and data spec, the fit's configuration, the seed,
    the added views' cache folder (None: none), the design matrix of a split, the resumed fit
    ``refit(model, fit_cfg, X, Y) -> (model, report)`` and the data cap ``data_fits(spec) -> bool``."""

    scene: object
    spec: object
    fit_cfg: object
    seed: int
    cache: Path | None
    design: Callable
    refit: Callable
    data_fits: Callable


def plan(report: dict, tree, width: int, height: int, yields: dict, per_leaf: int | None = None):
    """(leaf ids, views per leaf, unfed leaf count) of one round, worst leaf first: the starving
    leaves of ``report`` that can still be fed, each with ``per_leaf`` views or (None) views sized
    to its deficit (module doc); ``yields``: node id -> samples per aimed view measured before."""
    st = report.get("starving") or {}
    ids = np.asarray(st.get("leaf_ids") or [], np.int64)
    child = np.asarray(st.get("child_samples") or [], np.float64)
    noisy = np.asarray((report.get("leaf") or {}).get("within_noise", np.zeros(tree.num_leaves, bool)), bool)
    above = ~noisy[ids] if len(ids) else np.zeros(0, bool)  # a leaf within its noise is never fed
    ids, child = ids[above], child[above]
    if not len(ids):
        return [], [], 0
    need = np.maximum(int(st["min_samples"]) - child, 1.0)
    nodes = np.asarray(tree.leaf_node)[ids]
    first = FIRST_YIELD * int(width) * int(height)
    y = np.array([yields.get(int(n), first) for n in nodes], np.float64)
    feedable = y > 0
    if per_leaf is None:
        counts = np.clip(np.ceil(need / np.where(feedable, y, 1.0)), 1, MAX_VIEWS_PER_LEAF).astype(np.int64)
    else:
        counts = np.full(len(ids), int(per_leaf), np.int64)
    err = np.asarray((report.get("leaf") or {}).get("err", np.zeros(tree.num_leaves)), np.float64)[ids]
    order = np.argsort(-err, kind="stable")
    keep = order[feedable[order]]
    return ids[keep].tolist(), counts[keep].tolist(), int((~feedable).sum())


def admitted(counts: list[int], budget_views: int) -> list[int]:
    """``counts`` (worst leaf first) cut to ``budget_views`` in all: scaled down alike (one view at
    least), then the last leaves dropped (0) until the sum fits."""
    c = np.asarray(counts, np.int64)
    total = int(c.sum())
    if total <= budget_views:
        return c.tolist()
    c = np.maximum(1, (c * budget_views) // max(total, 1))
    over = np.cumsum(c) > budget_views
    c[over] = 0
    return c.tolist()


def trace_allowance(run: GrowthRun, spent_s: float) -> float | None:
    """Seconds a round's views may take (None: no time cap): half of what ``partition.time_budget_s``
    leaves after ``spent_s`` (the fit, the resumed fits and the views so far); the resumed fit gets
    the rest."""
    budget = run.fit_cfg.time_budget_s
    return None if budget is None else max(float(budget) - spent_s, 0.0) / 2.0


def budget_views(run: GrowthRun, planned: int, views_now: int, spent_s: float,
                 per_view_s: float) -> tuple[int, str | None]:
    """(views the caps admit of ``planned``, the cap that cut them or None): the data cap (halved
    until the grown data fits) and the time cap (:func:`trace_allowance` at ``per_view_s``)."""
    n, limit = int(planned), None
    while n > 0 and not run.data_fits(grown_spec(run.spec, views_now + n)):
        n, limit = n // 2, "data cap"
    left = trace_allowance(run, spent_s)
    if left is not None:
        by_time = int(left // max(per_view_s, 1e-9))
        if by_time < n:
            n, limit = by_time, "time budget"
    return n, limit


def grown_spec(spec, views: int):
    """``spec`` with ``views`` training views (one camera per light), for the data cap."""
    return dataclasses.replace(spec, lights={**spec.lights, "train": int(views)}, cameras={**spec.cameras, "train": 1})


def grow(run: GrowthRun, model, report: dict, train, X_train, fit_s: float, per_leaf: int | None = None,
         max_rounds: int = MAX_ROUNDS):
    """Growth rounds from a finished fit (module doc): (model, report, training split, its design
    matrix, record). ``per_leaf``: a fixed view count per leaf (``starving_views``; None: sized to
    the deficits); ``fit_s``: the fit's seconds."""
    spec, fit_cfg = run.spec, run.fit_cfg
    base_views = views_now = int(spec.lights["train"] * spec.cameras["train"])
    per_view_s = float(train.seconds) / max(base_views, 1)
    yields: dict[int, float] = {}
    rounds, spent_s, added = [], float(fit_s), {"views": 0, "samples": 0, "seconds": 0.0}
    stopped = "round limit"
    for r in range(int(max_rounds)):
        ids, counts, unfed = plan(report, model.tree, spec.width, spec.height, yields, per_leaf)
        if not ids:
            stopped = "nothing starves" if not unfed else "no starving leaf can be fed"
            break
        n, limit = budget_views(run, sum(counts), views_now, spent_s, per_view_s)
        counts = admitted(counts, n)
        fed = [(l, c) for l, c in sorted(zip(ids, counts)) if c > 0]
        if not fed:
            stopped = limit or "nothing admitted"
            break
        trace_s = trace_allowance(run, spent_s)
        rec, model, report, train, X_train, fit_round_s = _round(run, r, fed, model, report, train, views_now, spent_s,
                                                                 trace_s)
        limit = limit or ("time budget" if rec["views"] < sum(c for _, c in fed) else None)
        rec.update(unfed=unfed, limit=limit)
        rounds.append(rec)
        for node, got in zip(rec["nodes"], rec["yield_per_view"]):
            if got is not None:  # a leaf the time cap left without views keeps its guess
                yields[node] = got
        views_now += rec["views"]
        spent_s += rec["seconds"] + fit_round_s
        added = {"views": added["views"] + rec["views"], "samples": added["samples"] + rec["samples"],
                 "seconds": added["seconds"] + rec["seconds"]}
        per_view_s = added["seconds"] / max(added["views"], 1)
        if limit:
            stopped = limit
            break
    else:
        if not (report.get("starving") or {}).get("count"):
            stopped = "nothing starves"
    record = {"rounds": rounds, "stopped": stopped, "base_views": base_views, **added,
              "fit_s": float(sum(x["fit_s"] for x in rounds)),
              "budget": {"time_budget_s": fit_cfg.time_budget_s, "per_view_s": per_view_s, "max_rounds": int(max_rounds),
                         "max_views_per_leaf": MAX_VIEWS_PER_LEAF if per_leaf is None else int(per_leaf)},
              "starving_after": int((report.get("starving") or {}).get("count", 0))}
    return model, report, train, X_train, record


def _round(run: GrowthRun, r: int, fed: list, model, report: dict, train, views_now: int, spent_s: float,
           trace_s: float | None):
    """One round: views aimed at the ``fed`` leaves ((leaf, views) pairs), traced (those begun within
    ``trace_s`` seconds, None: all), appended, the fit resumed with what the time cap leaves after
    ``spent_s`` and the trace. (record, model, report, training split, design matrix, the resumed
    fit's seconds)."""
    spec, fit_cfg = run.spec, run.fit_cfg
    ids, counts = [l for l, _ in fed], [c for _, c in fed]
    pos = train.arrays["position"]
    lo, hi = model.tree.leaf_boxes()
    boxes = (np.asarray(lo)[ids], np.asarray(hi)[ids])
    aims = starving.starved_children(model.tree, ids, pos, fit_cfg.split_rule)
    stream = (r,) if r else ()
    views = starving.aimed_views(run.scene, aims, counts, spec.width, spec.height, spec.fov_range, run.seed,
                                 first_index=views_now, stream=stream)
    until = None if trace_s is None else time.perf_counter() + max(trace_s, 0.0)
    extra, traced = starving.views_dataset(run.scene, views, spec.spp, run.seed, views_now, stream, run.cache, until)
    views = views[:traced]  # the time cap may have ended the trace early: the leaves' counts follow
    counts = np.bincount(np.repeat(np.arange(len(ids)), counts)[:traced], minlength=len(ids)).tolist()
    grown = starving.extended(train, extra)
    X_grown = run.design(grown)
    st = report.get("starving") or {}
    child_before = dict(zip(st.get("leaf_ids") or [], st.get("child_samples") or []))
    budget = fit_cfg.time_budget_s
    t0 = time.perf_counter()
    left = None if budget is None else max(float(budget) - spent_s - float(extra.seconds), 1e-6)
    fit_round = fit_cfg if budget is None else dataclasses.replace(fit_cfg, time_budget_s=left)
    model2, report2 = run.refit(model, fit_round, X_grown, grown.target)
    fit_round_s = time.perf_counter() - t0
    nodes = [int(n) for n in np.asarray(model.tree.leaf_node)[ids]]
    leaf_nodes = {int(n) for n in np.asarray(model2.tree.leaf_node)}
    in_aim = starving.samples_in_boxes(extra.arrays["position"], aims)
    rec = {"round": r, "leaves": ids, "nodes": nodes, "views_per_leaf": counts, "views": len(views),
           "aims": [np.asarray(aims[0]).tolist(), np.asarray(aims[1]).tolist()],
           "samples": int(extra.size), "seconds": float(extra.seconds), "traced_s": float(extra.fresh_seconds),
           "from_cache": bool(extra.fresh_seconds == 0.0),
           "child_samples_before": [int(child_before.get(l, -1)) for l in ids],
           "samples_in_leaves_before": starving.samples_in_boxes(pos, boxes),
           "samples_in_leaves_after": starving.samples_in_boxes(grown.arrays["position"], boxes),
           "samples_in_smaller_children_before": starving.samples_in_boxes(pos, aims),
           "samples_in_smaller_children_after": starving.samples_in_boxes(grown.arrays["position"], aims),
           "yield_per_view": [float(k) / float(c) if c else None for k, c in zip(in_aim, counts)],
           "split": int(sum(n not in leaf_nodes for n in nodes)),
           "leaves_before": int(model.num_leaves), "leaves_after": int(model2.num_leaves),
           "starving_after": int((report2.get("starving") or {}).get("count", 0)), "fit_s": float(fit_round_s)}
    return rec, model2, report2, grown, X_grown, fit_round_s
