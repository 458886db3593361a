"""The adaptive fit split into independent kd-subtrees, so that one scene's fit spreads over workers.

:func:`fit_top` runs the adaptive fit (:mod:`rrf.model.ensemble.fit`) in one process until its tree
has split ``depth`` times; the leaves due for training next (the frontier) become subtree roots.
:func:`fit_subtree` fits one subtree alone by the same rules (train vmapped, measure, keep_better,
split), warm-started from its root's parent network, on the training samples of its root's expanded
box, its leaf errors measured on the samples the tree assigns to it, with the whole fit's root-box
padding, input floors and output floor; its depth limit is ``max_depth`` minus its root's depth and
its leaf cap an equal share of what ``max_leaves`` leaves after the top stage (the merged tree never
exceeds it). :func:`merge_subtrees` grafts every subtree into the top tree at its root leaf: one
:class:`RRFModel` and the fit report of one process.

What equals what. A subtree's fit reads nothing of the other subtrees, so the merged model is the
same, bit for bit, however the subtrees are spread over jobs, one process included. Against
:func:`fit_rrf` in one process: the same tree and the same networks up to float32 rounding where the
leaf cap does not bind and no leaf draws a subset (``max_samples_per_leaf``): a vmapped step pads each
leaf's rows to the longest leaf of its round, and the length of a reduction changes its rounding.
A leaf's subset and Adam keys are seeded by its node index; inside a subtree that is the subtree's own
numbering (fit_rrf's follows the order in which every leaf of the whole tree split), so a subsampled
leaf draws another subset of the same size from the same samples.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from rrf.model import features, partition
from rrf.model.ensemble.fit import OPTIONAL_REASONS, STOP_REASONS, AdaptiveFit, assemble_model
from rrf.model.ensemble.fit_config import FitConfig
from rrf.model.ensemble.leaf_errors import leaf_errors as _leaf_errors
from rrf.model.ensemble.grouped import predict_grouped
from rrf.model.ensemble.model import RRFModel
from rrf.model.train import rel_l2

TREE_FIELDS = ("lo", "hi", "axis", "split", "left", "right", "leaf", "node_depth", "leaf_node")


def _one_size(cfg: FitConfig) -> tuple:
    sizes = cfg.candidates()
    if len(sizes) != 1:
        raise ValueError(f"a fit split into subtrees takes one network size, got {len(sizes)} (model.grow)")
    return sizes[0]


def _run_rounds(fit: AdaptiveFit, max_splits: int | None) -> tuple[dict, list[int]]:
    """Rounds of train, measure, split until nothing splits or ``max_splits`` rounds have split;
    (the report of the last measured tree, the leaves it split in its last round)."""
    while True:
        train_s, n_samples, inits = fit.train_new_leaves()
        model, ev = fit.measure(inits)
        fit.record(ev, train_s, n_samples)
        split_ids = fit.choose_splits(ev)
        report = fit.report(model, ev)
        if not split_ids:
            return report, []
        fit.split(split_ids)
        if max_splits is not None and fit.round >= max_splits:
            return report, split_ids


def fit_top(X, Y, Xv, Yv, attributes, cfg: FitConfig, depth: int, val_noise_var=None) -> dict:
    """The top stage: the adaptive fit until its tree has split ``depth`` times (0: not at all).

    Returns the state the subtree jobs and the merge read (plain arrays, picklable): the tree, every
    leaf's network and norms, the frontier leaves with their warm starts, the finished leaves' report
    rows, the fit's padding and floors, and the rounds run."""
    if depth < 0:
        raise ValueError(f"the top stage's depth must be >= 0, got {depth}")
    attributes = features.as_attributes(attributes)
    fit = AdaptiveFit(X, Y, Xv, Yv, attributes, _one_size(cfg), 0, cfg, None, val_noise_var)
    done: dict = {}
    if depth == 0:
        frontier = [0]
    else:
        report, split_ids = _run_rounds(fit, depth)
        frontier = list(fit.to_train) if split_ids else []
        finished = [l for l in range(len(report["leaf"]["err"])) if l not in set(split_ids)]
        done = {l: {k: np.asarray(v)[l] for k, v in report["leaf"].items()} for l in finished}
    return {
        "tree": fit.tree, "params": list(fit.params), "norms": list(fit.norms), "attributes": attributes,
        "hidden": fit.hidden, "frontier": frontier, "warm": {l: fit.parent.get(l) for l in frontier},
        "done": done, "context": {"pad": fit.pad, "floor": fit.floor, "out_floor": fit.out_floor},
        "rounds": list(fit.rounds), "timings": dict(fit.timings), "reverted": fit.reverted,
    }


class _SubtreeFit(AdaptiveFit):
    """The adaptive fit of one subtree: its training samples are those of its root's expanded box,
    ``inside`` marks the ones its tree holds (the samples its leaf errors are measured on)."""

    def __init__(self, X, Y, Xv, Yv, Vv, inside, attributes, hidden, cfg: FitConfig, context: dict, warm):
        super().__init__(X, Y, Xv, Yv, attributes, hidden, 0, cfg, None, Vv)
        self.pad, self.floor, self.out_floor = context["pad"], context["floor"], context["out_floor"]
        self.inside = inside
        self.parent = {0: warm}

    def leaf_errors(self, model) -> dict:
        i = self.inside
        return _leaf_errors(model, self.X[i], self.Y[i], self.Xv, self.Yv, self.cfg.min_val_samples, self.Vv)


def subtree_budget(top: dict, cfg: FitConfig) -> int | None:
    """Leaves each subtree may grow to: an equal share of the leaves max_leaves leaves after the top stage;
    None (derived caps) lets each job derive its own from its data and its machine."""
    if cfg.max_leaves is None:
        return None
    n = max(1, len(top["frontier"]))
    return 1 + max(0, cfg.max_leaves - top["tree"].num_leaves) // n


def fit_subtree(X, Y, Xv, Yv, top: dict, index: int, cfg: FitConfig, val_noise_var=None) -> dict:
    """Fit subtree ``index`` (rooted at the top stage's frontier leaf ``top["frontier"][index]``) alone.

    X, Y, Xv, Yv, val_noise_var: the whole fit's data (the subtree takes its own rows). Returns its
    tree, networks, norms and fit report (picklable)."""
    tree, leaf = top["tree"], int(top["frontier"][index])
    node = int(tree.leaf_node[leaf])
    lo, hi = np.asarray(tree.lo[node]), np.asarray(tree.hi[node])
    elo, ehi = partition.expand_boxes(lo, hi, cfg.overlap, top["context"]["pad"])
    rows = np.flatnonzero(partition.in_box(X[:, :3], elo, ehi))
    inside = np.asarray(partition.lookup(tree, X[rows, :3])) == leaf
    depth = None if cfg.max_depth is None else cfg.max_depth - int(tree.node_depth[node])
    sub_cfg = dataclasses.replace(cfg, bounds=(lo, hi), max_depth=depth, max_leaves=subtree_budget(top, cfg))
    if Xv is not None and len(Xv):
        vrows = np.flatnonzero(np.asarray(partition.lookup(tree, Xv[:, :3])) == leaf)
        Xv, Yv = Xv[vrows], Yv[vrows]
        val_noise_var = None if val_noise_var is None else val_noise_var[vrows]
    fit = _SubtreeFit(X[rows], Y[rows], Xv, Yv, val_noise_var, inside, top["attributes"], top["hidden"], sub_cfg,
                      top["context"], top["warm"][leaf])
    report, _ = _run_rounds(fit, None)
    return {"index": int(index), "leaf": leaf, "tree": fit.tree, "params": list(fit.params), "norms": list(fit.norms),
            "report": report}


def graft(fields: dict, leaf: int, sub: partition.KDTree) -> np.ndarray:
    """Graft ``sub`` (a tree whose root box is leaf ``leaf``'s) into the tree arrays ``fields`` in place
    of that leaf; returns the merged leaf id of each of sub's leaves (its leaf 0 keeps id ``leaf``, the
    others are appended)."""
    n_f = int(fields["leaf_node"][leaf])
    if not (np.array_equal(sub.lo[0], fields["lo"][n_f]) and np.array_equal(sub.hi[0], fields["hi"][n_f])):
        raise ValueError(f"the subtree's root box is not leaf {leaf}'s")
    M, L = len(fields["axis"]), len(fields["leaf_node"])
    node_map = np.r_[n_f, M + np.arange(sub.num_nodes - 1)].astype(np.int32)
    leaf_map = np.r_[leaf, L + np.arange(sub.num_leaves - 1)].astype(np.int32)
    s = {k: np.asarray(getattr(sub, k)) for k in TREE_FIELDS}
    mapped = {"left": np.where(s["left"] >= 0, node_map[np.maximum(s["left"], 0)], -1),
              "right": np.where(s["right"] >= 0, node_map[np.maximum(s["right"], 0)], -1),
              "leaf": np.where(s["leaf"] >= 0, leaf_map[np.maximum(s["leaf"], 0)], -1),
              "node_depth": s["node_depth"] + fields["node_depth"][n_f]}
    for k in ("lo", "hi", "axis", "split", "left", "right", "leaf", "node_depth"):
        col = mapped.get(k, s[k]).astype(fields[k].dtype)
        fields[k][n_f] = col[0]
        fields[k] = np.concatenate([fields[k], col[1:]])
    fields["leaf_node"][leaf] = node_map[s["leaf_node"][0]]
    fields["leaf_node"] = np.concatenate([fields["leaf_node"], node_map[s["leaf_node"][1:]]]).astype(np.int32)
    return leaf_map


def merge_subtrees(top: dict, subtrees: list[dict], cfg: FitConfig, Xv=None, Yv=None) -> tuple[RRFModel, dict]:
    """One model from the top stage and every one of its subtrees (any order); (model, fit report with
    the per-leaf rows of the one-process report, the top stage's rounds and each subtree's)."""
    subs = sorted(subtrees, key=lambda s: s["index"])
    if [s["index"] for s in subs] != list(range(len(top["frontier"]))):
        raise ValueError(f"merge needs subtrees 0..{len(top['frontier']) - 1}, got {[s['index'] for s in subs]}")
    fields = {k: np.asarray(getattr(top["tree"], k)).copy() for k in TREE_FIELDS}
    params, norms = list(top["params"]), list(top["norms"])
    rows = dict(top["done"])
    for s in subs:
        ids = graft(fields, s["leaf"], s["tree"])
        for j, l in enumerate(ids):
            if l < len(params):
                params[l], norms[l] = s["params"][j], s["norms"][j]
            else:
                params.append(s["params"][j])
                norms.append(s["norms"][j])
            rows[int(l)] = {k: np.asarray(v)[j] for k, v in s["report"]["leaf"].items()}
    depth = int(fields["node_depth"][fields["leaf_node"]].max())
    tree = partition.KDTree(**fields, depth=depth)
    model = assemble_model(tree, params, norms, top["attributes"], top["hidden"], cfg.clip, cfg.overlap)
    leaf = {k: np.stack([rows[l][k] for l in range(model.num_leaves)]) for k in rows[0]} if rows else {}
    leaf["depth"] = tree.leaf_depths()
    reasons = [str(r) for r in leaf["stopped_by"]]
    passed = np.isin(reasons, ("error_threshold", "noise"))
    val = float(rel_l2(np.asarray(predict_grouped(model, Xv)), Yv)) if Xv is not None and len(Xv) else float("nan")
    report = {
        "hidden": list(top["hidden"]), "optimizer": cfg.optimizer, "num_leaves": model.num_leaves,
        "num_params": model.num_params, "model_bytes": model.model_bytes, "passed": bool(passed.all()),
        "val_rel_l2": val, "noise_factor": cfg.noise_factor,
        "leaves_within_noise": int(np.sum(leaf["within_noise"])),
        "leaves_stopped_by": {r: reasons.count(r) for r in STOP_REASONS if r in reasons or r not in OPTIONAL_REASONS},
        "rounds": top["rounds"], "subtree_rounds": [s["report"]["rounds"] for s in subs], "leaf": leaf,
        **{k: top["timings"][k] + sum(s["report"][k] for s in subs) for k in top["timings"]},
    }
    return model, report


def fit_split(X, Y, Xv, Yv, attributes, cfg: FitConfig, depth: int, val_noise_var=None, jobs: int = 1
              ) -> tuple[RRFModel, dict]:
    """The whole split fit in one process: the top stage, every subtree (job by job, each job's
    share :func:`job_share`), the merge. The result does not depend on ``jobs``."""
    top = fit_top(X, Y, Xv, Yv, attributes, cfg, depth, val_noise_var)
    subs = [fit_subtree(X, Y, Xv, Yv, top, i, cfg, val_noise_var)
            for job in range(jobs) for i in job_share(len(top["frontier"]), jobs, job)]
    return merge_subtrees(top, subs, cfg, Xv, Yv)


def job_share(count: int, jobs: int, job: int) -> list[int]:
    """The items (subtrees, shards) of job ``job`` of ``jobs``: every jobs-th from ``job`` (disjoint,
    together all ``count``)."""
    if jobs < 1 or not 0 <= job < jobs:
        raise ValueError(f"job must be in 0..jobs-1 with jobs >= 1, got job {job} of {jobs}")
    return list(range(job, count, jobs))
