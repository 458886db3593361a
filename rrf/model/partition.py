"""kd-tree over surface position (world units) for the per-leaf RRFs.

Arrays-based: node m has a box ``lo[m], hi[m]`` (3,), a split ``axis[m]`` (-1 for a leaf) and
``split[m]`` (the midpoint of the node box's longest axis, float32), children ``left[m]``,
``right[m]``, and ``leaf[m]`` (leaf id, -1 for internal nodes). ``leaf_node[l]`` is the node of leaf l.

Tie rule: a point whose coordinate is < split goes left, otherwise right, so a leaf covers
[lo, split) x ... (half-open) except at the root's upper faces. Points outside the root box descend
the same way, which equals clamping them to the root box first: they land in the nearest leaf.
Trees are built and grown on the host (numpy); :func:`lookup` is jitted.

Splitting keeps leaf ids stable: when leaf l splits, its left child keeps id l and its right child
gets the next free id, so existing per-leaf arrays only need new rows appended.
"""
from __future__ import annotations

import dataclasses
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np


@partial(
    jax.tree_util.register_dataclass,
    data_fields=["lo", "hi", "axis", "split", "left", "right", "leaf", "node_depth", "leaf_node"],
    meta_fields=["depth"],
)
@dataclasses.dataclass(frozen=True)
class KDTree:
    """Node arrays (M nodes, L leaves); ``depth`` = max leaf depth (static, root = 0)."""

    lo: np.ndarray  # (M, 3) float32
    hi: np.ndarray  # (M, 3) float32
    axis: np.ndarray  # (M,) int32, -1 at leaves
    split: np.ndarray  # (M,) float32
    left: np.ndarray  # (M,) int32, -1 at leaves
    right: np.ndarray  # (M,) int32, -1 at leaves
    leaf: np.ndarray  # (M,) int32, -1 at internal nodes
    node_depth: np.ndarray  # (M,) int32
    leaf_node: np.ndarray  # (L,) int32
    depth: int

    @property
    def num_nodes(self) -> int:
        return int(np.shape(self.axis)[0])

    @property
    def num_leaves(self) -> int:
        return int(np.shape(self.leaf_node)[0])

    def leaf_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of every leaf, (L, 3) each."""
        ln = np.asarray(self.leaf_node)
        return np.asarray(self.lo)[ln], np.asarray(self.hi)[ln]

    def leaf_depths(self) -> np.ndarray:
        return np.asarray(self.node_depth)[np.asarray(self.leaf_node)]

    def nbytes(self) -> int:
        return int(sum(np.asarray(getattr(self, f)).nbytes for f in
                       ("lo", "hi", "axis", "split", "left", "right", "leaf", "node_depth", "leaf_node")))


def root_tree(lo, hi) -> KDTree:
    """A one-leaf tree over the box [lo, hi] (3,)."""
    lo = np.asarray(lo, np.float32).reshape(1, 3)
    hi = np.asarray(hi, np.float32).reshape(1, 3)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi >= lo)):
        raise ValueError(f"bad root box lo={lo.ravel().tolist()} hi={hi.ravel().tolist()}")
    i = lambda v: np.array([v], np.int32)  # noqa: E731
    return KDTree(lo, hi, i(-1), np.zeros(1, np.float32), i(-1), i(-1), i(0), i(0), i(0), 0)


def split_plane(lo: np.ndarray, hi: np.ndarray) -> tuple[int, np.float32]:
    """(axis, value): midpoint of the longest axis of the box (first axis on ties), float32."""
    lo = np.asarray(lo, np.float32)
    hi = np.asarray(hi, np.float32)
    ax = int(np.argmax(hi - lo))
    return ax, np.float32(lo[ax] + (hi[ax] - lo[ax]) * np.float32(0.5))


def child_boxes(tree: KDTree, leaf_id: int):
    """((lo_l, hi_l), (lo_r, hi_r)) the two children of a leaf would get."""
    n = int(tree.leaf_node[leaf_id])
    lo, hi = np.asarray(tree.lo[n]), np.asarray(tree.hi[n])
    ax, s = split_plane(lo, hi)
    hl, lr = hi.copy(), lo.copy()
    hl[ax] = s
    lr[ax] = s
    return (lo.copy(), hl), (lr, hi.copy())


def split_leaves(tree: KDTree, leaf_ids) -> tuple[KDTree, np.ndarray]:
    """Split the given leaves at their midpoints.

    Returns (new tree, origin) with origin[l_new] = the old leaf whose box contains leaf l_new.
    Leaf l keeps id l (as its left child); right children get ids L, L+1, ... in the given order.
    """
    leaf_ids = [int(l) for l in leaf_ids]
    if len(set(leaf_ids)) != len(leaf_ids):
        raise ValueError("split_leaves: duplicate leaf ids")
    f = {k: np.asarray(getattr(tree, k)).copy() for k in
         ("lo", "hi", "axis", "split", "left", "right", "leaf", "node_depth", "leaf_node")}
    L = tree.num_leaves
    origin = list(range(L))
    for l in leaf_ids:
        if not 0 <= l < L:
            raise ValueError(f"split_leaves: leaf id {l} out of range [0, {L})")
        n = int(f["leaf_node"][l])
        (lo_l, hi_l), (lo_r, hi_r) = child_boxes(tree, l)
        ax, s = split_plane(f["lo"][n], f["hi"][n])
        m = f["axis"].shape[0]
        new_r = len(origin)
        d = f["node_depth"][n] + 1
        f["lo"] = np.concatenate([f["lo"], lo_l[None], lo_r[None]])
        f["hi"] = np.concatenate([f["hi"], hi_l[None], hi_r[None]])
        f["axis"] = np.concatenate([f["axis"], [-1, -1]]).astype(np.int32)
        f["split"] = np.concatenate([f["split"], [0, 0]]).astype(np.float32)
        f["left"] = np.concatenate([f["left"], [-1, -1]]).astype(np.int32)
        f["right"] = np.concatenate([f["right"], [-1, -1]]).astype(np.int32)
        f["leaf"] = np.concatenate([f["leaf"], [l, new_r]]).astype(np.int32)
        f["node_depth"] = np.concatenate([f["node_depth"], [d, d]]).astype(np.int32)
        f["axis"][n], f["split"][n] = ax, s
        f["left"][n], f["right"][n], f["leaf"][n] = m, m + 1, -1
        f["leaf_node"][l] = m
        f["leaf_node"] = np.concatenate([f["leaf_node"], [m + 1]]).astype(np.int32)
        origin.append(l)
    depth = int(f["node_depth"][f["leaf_node"]].max())
    return KDTree(**f, depth=depth), np.asarray(origin, np.int32)


def uniform_tree(lo, hi, depth: int) -> KDTree:
    """A complete tree of the given depth (2**depth leaves), for tests and baselines."""
    t = root_tree(lo, hi)
    for _ in range(depth):
        t, _ = split_leaves(t, range(t.num_leaves))
    return t


@partial(jax.jit, static_argnames=("depth",))
def _lookup(axis, split, left, right, leaf, points, depth: int):
    node = jnp.zeros(points.shape[0], jnp.int32)

    def body(_, node):
        a = axis[node]
        c = jnp.take_along_axis(points, jnp.maximum(a, 0)[:, None], axis=1)[:, 0]
        nxt = jnp.where(c < split[node], left[node], right[node])
        return jnp.where(a < 0, node, nxt)

    node = jax.lax.fori_loop(0, depth, body, node)
    return leaf[node]


def lookup(tree: KDTree, points) -> jax.Array:
    """Leaf id (N,) int32 of each point (N, 3); jitted descent, ``tree.depth`` steps of gathers."""
    points = jnp.asarray(points, jnp.float32)
    return _lookup(tree.axis, tree.split, tree.left, tree.right, tree.leaf, points, depth=tree.depth)


def lookup_bruteforce(tree: KDTree, points) -> np.ndarray:
    """Numpy reference for :func:`lookup`: clamp to the root box, then half-open box tests."""
    p = np.asarray(points, np.float32)
    rlo, rhi = np.asarray(tree.lo[0]), np.asarray(tree.hi[0])
    p = np.minimum(np.maximum(p, rlo), rhi)
    lo, hi = tree.leaf_boxes()
    inside = (p[:, None, :] >= lo[None]) & ((p[:, None, :] < hi[None]) | (hi[None] == rhi[None, None]))
    inside = inside.all(axis=2)
    if not np.all(inside.sum(axis=1) == 1):
        raise AssertionError("brute-force lookup: a point is in zero or several leaves")
    return np.argmax(inside, axis=1).astype(np.int32)


def expand_boxes(lo, hi, overlap: float = 0.1, pad: float = 0.0):
    """Grow boxes (.., 3) by ``overlap`` times their extent per side, plus ``pad`` (absolute)."""
    lo = np.asarray(lo, np.float64)
    hi = np.asarray(hi, np.float64)
    g = overlap * (hi - lo) + pad
    return lo - g, hi + g


def in_box(points, lo, hi) -> np.ndarray:
    """(N,) bool: points (N, 3) inside the closed box [lo, hi]."""
    p = np.asarray(points)
    return np.all((p >= lo) & (p <= hi), axis=1)


# ------------------------------------------------------------------------------- leaf blending
# A point near a leaf boundary is shaded by every leaf whose training box (the leaf box grown by
# ``overlap`` times its extent per side, :func:`expand_boxes`) contains it, with weights that form a
# partition of unity (Shepard-normalised bump functions). Leaf l's unnormalised weight is a product
# over axes of two smoothsteps, one per face: with delta = width * overlap * extent (width in (0, 1]
# a fraction of the training margin), it rises from 0 at lo - delta to 1 at lo + delta and falls from
# 1 at hi - delta to 0 at hi + delta. Why this scheme: (a) its support is inside the leaf's training
# box, so no network is evaluated where it saw no data; (b) each weight is C^1 in position and the
# own leaf's is >= 1/8 everywhere inside its box (each factor >= smoothstep(1/2) = 1/2), so the
# normalised weights are C^1 and sum to 1; (c) a point inside no other leaf's support gets weight
# exactly 1 from its own leaf (set explicitly: XLA may divide by multiplying with a reciprocal), i.e. the unblended prediction;
# (d) between two equal leaves the two weights are smoothstep(t) and 1 - smoothstep(t): the blend is a
# symmetric cross-fade centred on the split plane. Positions are clamped to the root box first (like
# :func:`lookup`), so a point outside the tree blends like its clamped position.

class BlendTable(NamedTuple):
    """Per-model blending arrays (host numpy): leaf boxes lo, hi (L, 3), ramp half-widths delta
    (L, 3), candidates nbr (L, C) int32 (the leaf itself first, then every leaf whose support
    intersects its closed box, padded with -1), the root box rlo, rhi (3,). Every leaf whose support
    contains a point of leaf l's closed box is among l's candidates, so the blended set is the same
    from both sides of a split plane (continuity)."""

    lo: np.ndarray
    hi: np.ndarray
    delta: np.ndarray
    nbr: np.ndarray
    rlo: np.ndarray
    rhi: np.ndarray
    cbox: np.ndarray  # (L, C, 9) the candidates' lo, hi, delta per leaf (_candidate_boxes)
    inner: tuple | None = None  # (ilo, ihi) of inner_margins


def blend_table(tree: KDTree, overlap: float, width: float = 1.0) -> BlendTable:
    """The :class:`BlendTable` of a tree trained with ``overlap``; ``width`` in [0, 1] scales the
    ramps (0: no blending, every point weight 1 on its own leaf). Host-side, O(L^2) box tests."""
    if not (np.isfinite(overlap) and overlap >= 0):
        raise ValueError(f"blend overlap must be >= 0, got {overlap}")
    if not (np.isfinite(width) and 0.0 <= width <= 1.0):
        raise ValueError(f"blend width must be in [0, 1], got {width}")
    lo, hi = (np.asarray(a, np.float32) for a in tree.leaf_boxes())
    delta = (np.float32(width * overlap) * (hi - lo)).astype(np.float32)
    slo, shi = lo - delta, hi + delta  # supports (open boxes)
    touch = np.all((slo[None] <= hi[:, None]) & (shi[None] >= lo[:, None]), axis=2)  # [own, other]
    np.fill_diagonal(touch, False)
    L = lo.shape[0]
    C = 1 + int(touch.sum(axis=1).max(initial=0))
    nbr = np.full((L, C), -1, np.int32)
    nbr[:, 0] = np.arange(L, dtype=np.int32)
    r, c = np.nonzero(touch)
    pos = np.arange(r.size) - np.searchsorted(r, r)  # rank of each neighbour within its row
    nbr[r, 1 + pos] = c
    t = BlendTable(lo, hi, delta, nbr, np.asarray(tree.lo[0], np.float32), np.asarray(tree.hi[0], np.float32), None)
    t = t._replace(cbox=_candidate_boxes(t))
    return t._replace(inner=inner_margins(t))


def _smoothstep(t):
    t = jnp.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _face_weights(p, lo, hi, d):
    """Unnormalised weights (..., ) of boxes (lo, hi, d broadcast against p (..., 3)); d == 0: the
    indicator of the closed box."""
    safe = jnp.where(d > 0, 2.0 * d, 1.0)
    rise = jnp.where(d > 0, _smoothstep((p - (lo - d)) / safe), (p >= lo).astype(p.dtype))
    fall = jnp.where(d > 0, _smoothstep(((hi + d) - p) / safe), (p <= hi).astype(p.dtype))
    return jnp.prod(rise * fall, axis=-1)


def _candidate_boxes(table: BlendTable) -> np.ndarray:
    """(L, C, 9) float32 per leaf and candidate: support box lo, hi and ramp half-width delta; an
    empty slot is a far-away box (weight 0 everywhere). One contiguous row per leaf, so the jitted
    weights gather one row per point instead of 9 * C scattered values."""
    c = np.maximum(table.nbr, 0)
    box = np.concatenate([table.lo[c], table.hi[c], table.delta[c]], axis=2).astype(np.float32)
    empty = table.nbr < 0
    box[empty] = np.r_[np.full(3, 3e38), np.full(3, -3e38), np.ones(3)].astype(np.float32)
    return box


BLEND_CHUNK = 2048  # boundary points per step of the weight kernel; steps beyond the count are skipped


@partial(jax.jit, static_argnames=("chunk",))
def _blend_weights(cbox, nbr, rlo, rhi, points, leaf0, rows, n_rows, chunk: int):
    """(cap, C) normalised weights of the candidates of points[rows[i]] (rows padded to a static
    capacity, a multiple of ``chunk``); steps at or beyond ``n_rows`` are skipped (zeros)."""
    C = cbox.shape[1]

    def step(args):
        i, r = args

        def active(_):
            p = jnp.clip(points[r], rlo, rhi)[:, None, :]
            b = cbox[leaf0[r]]  # (chunk, C, 9): one row gather per point
            w = _face_weights(p, b[..., 0:3], b[..., 3:6], b[..., 6:9])
            total = jnp.sum(w, axis=1, keepdims=True)
            # a lone weight equals the sum exactly: give it exactly 1 (XLA may divide by a reciprocal multiply)
            return jnp.where(w == total, 1.0, w / total)

        return jax.lax.cond(i * chunk < n_rows, active, lambda _: jnp.zeros((chunk, C), points.dtype), None)

    nc = rows.shape[0] // chunk
    return jax.lax.map(step, (jnp.arange(nc, dtype=jnp.int32), rows.reshape(nc, chunk))).reshape(-1, C)


def inner_margins(table: BlendTable) -> tuple[np.ndarray, np.ndarray]:
    """(ilo, ihi) (L, 3): a point of leaf l strictly inside [ilo[l], ihi[l]] is in no other leaf's
    support. Leaf boxes tile space, so a candidate c's support reaches into l only within delta[c, a]
    of l's face on *every* axis a that separates the two boxes: it suffices to widen one of those
    faces' margins. Each candidate widens the separating face where it reaches least (relative to
    l's extent), so a large diagonal neighbour does not widen a whole face for the sake of a corner."""
    lo, hi, d, nbr = table.lo, table.hi, table.delta, table.nbr
    c = np.maximum(nbr[:, 1:], 0)
    ok = (nbr[:, 1:] >= 0)[..., None]
    below = ok & (hi[c] <= lo[:, None])  # (L, C-1, 3): candidate on the low side along the axis
    above = ok & (lo[c] >= hi[:, None])
    ext = np.maximum(hi - lo, 1e-30)[:, None, :]
    cost = np.where(below | above, d[c] / ext, np.inf)  # (L, C-1, 3)
    pick = np.argmin(cost, axis=2)[..., None] == np.arange(3)  # the one face each candidate widens
    mlo = np.max(np.where(below & pick, d[c], 0.0), axis=1, initial=0.0)
    mhi = np.max(np.where(above & pick, d[c], 0.0), axis=1, initial=0.0)
    # a face nobody crosses (the root box's, where the walls of a room lie) bounds nothing
    ilo = np.where(mlo > 0, lo + mlo, -np.inf)
    ihi = np.where(mhi > 0, hi - mhi, np.inf)
    return ilo.astype(np.float32), ihi.astype(np.float32)


@partial(jax.jit, static_argnames=("depth",))
def _lookup_inner(axis, split, left, right, leaf, ibox, rlo, rhi, points, depth: int):
    """(leaf (N,), inside (N,) bool): each point's leaf (:func:`lookup`) and whether it lies strictly
    inside that leaf's inner box (ibox (L, 6) = ilo, ihi)."""
    lf = _lookup(axis, split, left, right, leaf, points, depth=depth)
    p = jnp.clip(points, rlo, rhi)
    b = ibox[lf]
    return lf, jnp.all((p > b[:, :3]) & (p < b[:, 3:]), axis=1)


class BlendPairs(NamedTuple):
    """Leaf blending of N points (host numpy): ``leaf`` (N,) each point's own leaf; the (point,
    leaf) pairs of the points asked for: ``row`` (P,) point index (each point's own pair first, in
    row order, then the other leaves of boundary points), ``leaf_of`` (P,), ``weight`` (P,) (summing
    to 1 per point, all > 0: a clamped position is in its own leaf's closed box, where the own weight
    is >= 1/8); ``boundary`` the points whose candidates were weighed (outside their leaf's inner
    box)."""

    leaf: np.ndarray
    row: np.ndarray
    leaf_of: np.ndarray
    weight: np.ndarray
    boundary: int


def blend_lookup(tree: KDTree, table: BlendTable, points, rows=None, chunk: int = BLEND_CHUNK) -> BlendPairs:
    """Each point's own leaf (:func:`lookup`) and its (leaf, weight) pairs, for the points ``rows``
    (sorted indices; None: all). Points inside their leaf's inner box (:func:`inner_margins`) get
    the single pair (own leaf, 1) on the host; the others (boundary points) are compacted into a
    static capacity of N rows and weighed by the jitted kernel over their C candidates, skipping
    the unused chunks: shapes depend on (N, C) only, cost on the boundary count. Exact: every leaf
    whose support contains a point is among its candidates (no cap)."""
    points = jnp.asarray(points, jnp.float32)
    N = points.shape[0]
    rows = np.arange(N, dtype=np.int32) if rows is None else np.asarray(rows, np.int32)
    ilo, ihi = table.inner if table.inner is not None else inner_margins(table)
    leaf_d, inside = _lookup_inner(tree.axis, tree.split, tree.left, tree.right, tree.leaf,
                                   np.concatenate([ilo, ihi], axis=1), table.rlo, table.rhi, points, depth=tree.depth)
    leaf, inside = np.asarray(leaf_d), np.asarray(inside)
    lr = leaf[rows]
    pos = np.flatnonzero(~inside[rows]) if table.nbr.shape[1] > 1 else np.zeros(0, np.int64)
    b = rows[pos]
    cap = -(-max(N, 1) // chunk) * chunk
    padded = np.zeros(cap, np.int32)
    padded[: b.size] = b
    w = np.asarray(_blend_weights(table.cbox, table.nbr, table.rlo, table.rhi, points, leaf_d, padded,
                                  np.int32(b.size), chunk=chunk))[: b.size]
    # every point's own pair (weight 1 inside its inner box), then the boundary points' other leaves
    own_w = np.ones(rows.size, np.float32)
    own_w[pos] = w[:, 0]
    bi, ci = np.nonzero(w[:, 1:] > 0)
    ci += 1
    row = np.concatenate([rows, b[bi]])
    leaf_of = np.concatenate([lr, table.nbr[lr[pos[bi]], ci]]).astype(np.int32)
    weight = np.concatenate([own_w, w[bi, ci]])
    return BlendPairs(leaf, row, leaf_of, weight, int(b.size))


def support_count(table: BlendTable, points, leaf) -> np.ndarray:
    """(N,) int: how many leaves' supports contain each point (host numpy; diagnostics and the
    the number of pairs :func:`blend_lookup` gives each point)."""
    p = np.clip(np.asarray(points, np.float32), table.rlo, table.rhi)
    cand = table.nbr[np.asarray(leaf)]
    c = np.maximum(cand, 0)
    inside = np.all((p[:, None] > table.lo[c] - table.delta[c]) & (p[:, None] < table.hi[c] + table.delta[c]), axis=2)
    own = np.zeros_like(inside)
    own[:, 0] = True
    return np.sum((inside | own) & (cand >= 0), axis=1)


def blend_weights_bruteforce(table: BlendTable, points) -> np.ndarray:
    """Reference (N, L) float64 weights by a Python loop over every leaf (no candidate lists)."""
    p = np.clip(np.asarray(points, np.float64), table.rlo, table.rhi)
    L = table.lo.shape[0]

    def s(t):
        t = np.clip(t, 0.0, 1.0)
        return t * t * (3 - 2 * t)

    W = np.zeros((p.shape[0], L))
    for l in range(L):
        lo, hi, d = (np.asarray(a[l], np.float64) for a in (table.lo, table.hi, table.delta))
        f = np.ones(p.shape[0])
        for a in range(3):
            if d[a] > 0:
                f *= s((p[:, a] - (lo[a] - d[a])) / (2 * d[a])) * s(((hi[a] + d[a]) - p[:, a]) / (2 * d[a]))
            else:
                f *= (p[:, a] >= lo[a]) & (p[:, a] <= hi[a])
        W[:, l] = f
    return W / W.sum(axis=1, keepdims=True)
