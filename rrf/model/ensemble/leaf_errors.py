"""Per-leaf errors of a model on the adaptive fit's data: the stopping rule's measurements.

A leaf's error is rel_l2 = ||pred - ref|| / ||ref|| over the validation samples the tree assigns to
it, or over its training samples when it holds fewer than ``min_val_samples`` validation samples
(then it has no noise floor); the noise floor is ``train.per_leaf_noise_floor`` of the validation
targets' variances ``Vv``.
"""
from __future__ import annotations

import numpy as np

from rrf.model import partition, train
from rrf.model.ensemble.grouped import predict_grouped


def leaf_errors(model, X, Y, Xv, Yv, min_val_samples, Vv=None) -> dict:
    """{err, floor (L,), val, train (train.per_leaf_errors dicts), val_rel_l2, val_rel_mse,
    train_rel_l2} of ``model`` on the training (X, Y) and validation (Xv, Yv, may be None) samples."""
    L = model.num_leaves
    pt = np.asarray(predict_grouped(model, X))
    lt = np.asarray(partition.lookup(model.tree, X[:, :3]))
    tr = train.per_leaf_errors(pt, Y, lt, L)
    if Xv is not None and len(Xv):
        pv = np.asarray(predict_grouped(model, Xv))
        lv = np.asarray(partition.lookup(model.tree, Xv[:, :3]))
        va = train.per_leaf_errors(pv, Yv, lv, L)
        val_rel_l2, val_rel_mse = train.rel_l2(pv, Yv), train.rel_mse(pv, Yv)
        floor = train.per_leaf_noise_floor(Vv, Yv, lv, L) if Vv is not None else np.full(L, np.nan)
    else:
        va = {k: np.full(L, np.nan) for k in tr}
        va["count"] = np.zeros(L, np.int64)
        val_rel_l2 = val_rel_mse = float("nan")
        floor = np.full(L, np.nan)
    on_val = va["count"] >= min_val_samples
    err = np.where(on_val, va["rel_l2"], tr["rel_l2"])
    err = np.where(np.isnan(err), 0.0, err)
    return {"err": err, "floor": np.where(on_val, floor, np.nan), "val": va, "train": tr,
            "val_rel_l2": val_rel_l2, "val_rel_mse": val_rel_mse, "train_rel_l2": train.rel_l2(pt, Y)}
