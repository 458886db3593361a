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
"""
from __future__ import annotations

import numpy as np

from rrf.model import partition, train
from rrf.model.ensemble.grouped import predict_grouped

#: what a leaf's error was measured on (``judged_on`` codes, in this order)
MEASURES = ("val", "holdout", "train", "unjudged")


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


def leaf_errors(model, X, Y, Xv, Yv, min_val_samples, Vv=None, holdout=None) -> dict:
    """{err, floor (L,), judged_on (L,) indices into MEASURES, val, train, holdout
    (train.per_leaf_errors dicts; holdout None without one), val_rel_l2, val_rel_mse, train_rel_l2}
    of ``model`` on the training (X, Y) and validation (Xv, Yv, may be None) samples."""
    L = model.num_leaves
    pt = np.asarray(predict_grouped(model, X))
    lt = np.asarray(partition.lookup(model.tree, X[:, :3]))
    fit_rows = slice(None) if holdout is None else ~holdout
    tr = train.per_leaf_errors(pt[fit_rows], Y[fit_rows], lt[fit_rows], L)
    floor = np.full(L, np.nan)
    if Xv is not None and len(Xv):
        pv = np.asarray(predict_grouped(model, Xv))
        lv = np.asarray(partition.lookup(model.tree, Xv[:, :3]))
        va = train.per_leaf_errors(pv, Yv, lv, L)
        val_rel_l2, val_rel_mse = train.rel_l2(pv, Yv), train.rel_mse(pv, Yv)
        if Vv is not None:
            floor = train.per_leaf_noise_floor(Vv, Yv, lv, L)
    else:
        va = {k: np.full(L, np.nan) for k in tr}
        va["count"] = np.zeros(L, np.int64)
        val_rel_l2 = val_rel_mse = float("nan")
    on_val = va["count"] >= min_val_samples
    ho = None
    if holdout is None:
        judged = np.where(on_val, 0, 2)
        err = np.where(on_val, va["rel_l2"], tr["rel_l2"])
        floor = np.where(on_val, floor, np.nan)
    else:
        ho = train.per_leaf_errors(pt[holdout], Y[holdout], lt[holdout], L)
        on_ho = ~on_val & (ho["count"] >= min_val_samples)
        judged = np.where(on_val, 0, np.where(on_ho, 1, 3))
        err = np.where(on_val, va["rel_l2"], np.where(on_ho, ho["rel_l2"], tr["rel_l2"]))
        pooled = (ancestor_noise_floor(model.tree, Vv, Yv, lv, min_val_samples)
                  if Vv is not None and Xv is not None and len(Xv) else np.full(L, np.nan))
        floor = np.where(on_val, floor, np.where(on_ho, pooled, np.nan))
    err = np.where(np.isnan(err), 0.0, err)
    return {"err": err, "floor": floor, "judged_on": judged, "val": va, "train": tr, "holdout": ho,
            "val_rel_l2": val_rel_l2, "val_rel_mse": val_rel_mse,
            "train_rel_l2": train.rel_l2(pt[fit_rows], Y[fit_rows])}
