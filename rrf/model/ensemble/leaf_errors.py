"""Per-leaf errors of a model on the adaptive fit's data: the stopping rule's measurements.

A leaf's error is rel_l2 = ||pred - ref|| / ||ref|| over the validation samples the tree assigns to
it; its noise floor is ``train.per_leaf_noise_floor`` of those samples' target variances ``Vv``.
A leaf holding fewer than ``min_val_samples`` validation samples is measured otherwise:

- without a hold-out (``holdout=None``): on its training samples, with no noise floor;
- with one (``holdout``: (N,) bool, the training samples no leaf trains on, FitConfig.holdout_share):
  on its held-out samples, unseen by every network as validation samples are, with the noise floor of
  the smallest node containing it that holds ``min_val_samples`` validation samples
  (:func:`ancestor_noise_floor`); training and validation targets are traced alike, so the
  ancestor's relative noise stands for the leaf's. A leaf with too few held-out samples too is
  ``unjudged`` (the fit stops it).

``excess_se``: the standard error of err^2 - floor^2 from the spread of its per-sample terms
(squared residual less the sample's variance estimate on validation samples; the squared residual
on held-out ones, the pooled floor taken as known), samples taken as independent. FitConfig.noise_z
uses it to judge a leaf within its noise unless its excess is that many standard errors above what
noise_factor allows: with tens of samples the excess is measured no better than that.
"""
from __future__ import annotations

import numpy as np

from rrf.model import partition, train
from rrf.model.ensemble.grouped import predict_grouped

#: what a leaf's error was measured on (``judged_on`` codes, in this order)
MEASURES = ("val", "holdout", "train", "unjudged")
ON_VAL, ON_HOLDOUT, ON_TRAIN, UNJUDGED = range(len(MEASURES))


def node_parents(tree) -> np.ndarray:
    """(M,) parent node of every node of ``tree`` (the root's is itself)."""
    left, right = np.asarray(tree.left), np.asarray(tree.right)
    parent = np.arange(len(left))
    inner = np.flatnonzero(left >= 0)
    parent[left[inner]] = inner
    parent[right[inner]] = inner
    return parent


def ancestor_noise_floor(tree, var, ref, leaf, min_count: int) -> np.ndarray:
    """(L,) the noise floor sqrt(sum var / sum ref^2) over the validation samples (``leaf``: their
    leaf ids) of the smallest node containing each leaf (the leaf or an ancestor) that holds
    >= ``min_count`` of them; NaN where no node holds that many."""
    L, M = tree.num_leaves, tree.num_nodes
    v, r = np.asarray(var, np.float64).sum(1), (np.asarray(ref, np.float64) ** 2).sum(1)
    ln = np.asarray(tree.leaf_node)
    depth = np.asarray(tree.node_depth)
    parent = node_parents(tree)
    sums = np.zeros((M, 3))  # per node: count, sum var, sum ref^2 of the validation samples below it
    sums[ln] = np.stack([np.bincount(leaf, w, minlength=L) for w in (None, v, r)], 1)
    for d in range(int(depth.max()), 0, -1):  # children into parents, deepest level first
        at = np.flatnonzero(depth == d)
        np.add.at(sums, parent[at], sums[at])
    node = ln.copy()
    for _ in range(int(depth.max())):  # up until an ancestor holds enough (or the root)
        node = np.where(sums[node, 0] < min_count, parent[node], node)
    ok = sums[node, 0] >= min_count
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(ok, np.sqrt(sums[node, 1] / np.maximum(sums[node, 2], 1e-30)), np.nan)


def excess_se(terms, ref, leaf, num_leaves: int) -> np.ndarray:
    """(L,) standard error of sum(terms) / sum(ref^2) per leaf: sqrt(n var(terms)) / sum(ref^2) over
    its n samples (``terms`` (N,), ``ref`` (N, 3)); NaN below 2 samples."""
    t = np.asarray(terms, np.float64)
    leaf = np.asarray(leaf)
    n = np.bincount(leaf, minlength=num_leaves).astype(np.float64)
    s1, s2 = (np.bincount(leaf, w, minlength=num_leaves) for w in (t, t * t))
    ss = np.bincount(leaf, (np.asarray(ref, np.float64) ** 2).sum(1), minlength=num_leaves)
    with np.errstate(invalid="ignore", divide="ignore"):
        var = np.maximum(s2 - s1 * s1 / n, 0.0) / (n - 1)
        return np.where(n >= 2, np.sqrt(n * var) / np.maximum(ss, 1e-30), np.nan)


def leaf_errors(model, X, Y, Xv, Yv, min_val_samples, Vv=None, holdout=None) -> dict:
    """{err, floor, excess_se (L,), judged_on (L,) indices into MEASURES, val, train, holdout
    (train.per_leaf_errors dicts; holdout None without one), val_rel_l2, val_rel_mse, train_rel_l2}
    of ``model`` on the training (X, Y) and validation (Xv, Yv, may be None) samples."""
    L = model.num_leaves
    pt = np.asarray(predict_grouped(model, X))
    lt = np.asarray(partition.lookup(model.tree, X[:, :3]))
    fit_rows = slice(None) if holdout is None else ~holdout
    tr = train.per_leaf_errors(pt[fit_rows], Y[fit_rows], lt[fit_rows], L)
    floor, se_val = np.full(L, np.nan), np.full(L, np.nan)
    if Xv is not None and len(Xv):
        pv = np.asarray(predict_grouped(model, Xv))
        lv = np.asarray(partition.lookup(model.tree, Xv[:, :3]))
        va = train.per_leaf_errors(pv, Yv, lv, L)
        val_rel_l2, val_rel_mse = train.rel_l2(pv, Yv), train.rel_mse(pv, Yv)
        if Vv is not None:
            floor = train.per_leaf_noise_floor(Vv, Yv, lv, L)
            se_val = excess_se(((pv - Yv) ** 2).sum(1) - np.asarray(Vv, np.float64).sum(1), Yv, lv, L)
    else:
        va = {k: np.full(L, np.nan) for k in tr}
        va["count"] = np.zeros(L, np.int64)
        val_rel_l2 = val_rel_mse = float("nan")
    on_val = va["count"] >= min_val_samples
    ho = None
    if holdout is None:
        judged = np.where(on_val, ON_VAL, ON_TRAIN)
        err = np.where(on_val, va["rel_l2"], tr["rel_l2"])
        floor = np.where(on_val, floor, np.nan)
        se = np.where(on_val, se_val, np.nan)
    else:
        ho = train.per_leaf_errors(pt[holdout], Y[holdout], lt[holdout], L)
        on_ho = ~on_val & (ho["count"] >= min_val_samples)
        judged = np.where(on_val, ON_VAL, np.where(on_ho, ON_HOLDOUT, UNJUDGED))
        err = np.where(on_val, va["rel_l2"], np.where(on_ho, ho["rel_l2"], tr["rel_l2"]))
        pooled = (ancestor_noise_floor(model.tree, Vv, Yv, lv, min_val_samples)
                  if Vv is not None and Xv is not None and len(Xv) else np.full(L, np.nan))
        floor = np.where(on_val, floor, np.where(on_ho, pooled, np.nan))
        se_ho = excess_se(((pt[holdout] - Y[holdout]) ** 2).sum(1), Y[holdout], lt[holdout], L)
        se = np.where(on_val, se_val, np.where(on_ho, se_ho, np.nan))
    err = np.where(np.isnan(err), 0.0, err)
    return {"err": err, "floor": floor, "excess_se": se, "judged_on": judged, "val": va, "train": tr, "holdout": ho,
            "val_rel_l2": val_rel_l2, "val_rel_mse": val_rel_mse,
            "train_rel_l2": train.rel_l2(pt[fit_rows], Y[fit_rows])}
