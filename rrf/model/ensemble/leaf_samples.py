"""Which training samples each leaf trains on: the indices inside its box grown by the overlap.

A child's grown box lies inside its parent's (its box is inside the parent's and its extent, hence
its margin, is no larger; float rounding is monotonic, so this holds for the computed boxes too), so
a child's samples are found among its parent's: a round's membership costs the samples of the leaves
it splits, not the whole data set once per leaf. :func:`tree_members` rebuilds every leaf's set of
a given tree by the same descent from the root (resuming a fit).
"""
from __future__ import annotations

import numpy as np

from rrf.model import partition


def members_within(pos: np.ndarray, candidates: np.ndarray, lo, hi, overlap: float, pad: float) -> np.ndarray:
    """The ``candidates`` (sorted sample indices) whose positions lie in the box [lo, hi] grown by
    ``overlap`` times its extent per side plus ``pad`` (world units); sorted."""
    elo, ehi = partition.expand_boxes(lo, hi, overlap, pad)
    return candidates[partition.in_box(pos[candidates], elo, ehi)]


def tree_members(tree: partition.KDTree, pos: np.ndarray, overlap: float, pad: float) -> list[np.ndarray]:
    """Per leaf of ``tree``, the sorted indices of the samples ``pos`` (N, 3) in its grown box,
    found node by node from the root (each node filters its parent's set)."""
    lo, hi = np.asarray(tree.lo), np.asarray(tree.hi)
    left, right, leaf = np.asarray(tree.left), np.asarray(tree.right), np.asarray(tree.leaf)
    out: list[np.ndarray | None] = [None] * tree.num_leaves
    stack = [(0, members_within(pos, np.arange(len(pos)), lo[0], hi[0], overlap, pad))]
    while stack:
        node, idx = stack.pop()
        if leaf[node] >= 0:
            out[int(leaf[node])] = idx
            continue
        for child in (int(left[node]), int(right[node])):
            stack.append((child, members_within(pos, idx, lo[child], hi[child], overlap, pad)))
    return out
