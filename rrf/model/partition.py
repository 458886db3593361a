"""kd-tree over surface position (world units) for the per-leaf RRFs.

Arrays-based: node m has a box ``lo[m], hi[m]`` (3,), a split ``axis[m]`` (-1 for a leaf) and
``split[m]`` (float32; where a leaf splits is chosen by :data:`SPLIT_RULES`), children ``left[m]``,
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

from frames.compaction import compaction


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


#: Where a leaf splits. ``box``: the middle of its box's longest side. ``samples``: the middle of the
#: longest side of the bounding box of the training samples inside it, so that both children hold
#: surfaces however far the box reaches past them (a box-middle plane can leave every sample of a
#: leaf on one side, and the empty child then blocks the split).
SPLIT_RULES = ("box", "samples")


def split_plane(lo: np.ndarray, hi: np.ndarray) -> tuple[int, np.float32]:
    """(axis, value): midpoint of the longest axis of the box (first axis on ties), float32."""
    lo = np.asarray(lo, np.float32)
    hi = np.asarray(hi, np.float32)
    ax = int(np.argmax(hi - lo))
    return ax, np.float32(lo[ax] + (hi[ax] - lo[ax]) * np.float32(0.5))


def sample_split_plane(lo: np.ndarray, hi: np.ndarray, points: np.ndarray) -> tuple[int, np.float32]:
    """(axis, value): the middle of the longest side (first on ties) of the bounding box of the
    ``points`` (K, 3) that lie in the box [lo, hi]; the box's :func:`split_plane` where they span no
    length. The value lies in [lo, hi] on its axis, float32."""
    lo32, hi32 = np.asarray(lo, np.float32), np.asarray(hi, np.float32)
    p = np.asarray(points, np.float32).reshape(-1, 3)
    p = p[in_box(p, lo32, hi32)]
    if len(p) < 2:
        return split_plane(lo32, hi32)
    plo, phi = p.min(0), p.max(0)
    ext = phi - plo
    if not np.max(ext) > 0:
        return split_plane(lo32, hi32)
    ax = int(np.argmax(ext))
    return ax, np.float32(plo[ax] + ext[ax] * np.float32(0.5))


def child_boxes(tree: KDTree, leaf_id: int, plane: tuple[int, float] | None = None):
    """((lo_l, hi_l), (lo_r, hi_r)) the two children of a leaf would get when split at ``plane``
    ((axis, value); None: the box's middle, :func:`split_plane`)."""
    n = int(tree.leaf_node[leaf_id])
    lo, hi = np.asarray(tree.lo[n]), np.asarray(tree.hi[n])
    ax, s = split_plane(lo, hi) if plane is None else (int(plane[0]), np.float32(plane[1]))
    hl, lr = hi.copy(), lo.copy()
    hl[ax] = s
    lr[ax] = s
    return (lo.copy(), hl), (lr, hi.copy())


def split_leaves(tree: KDTree, leaf_ids, planes=None) -> tuple[KDTree, np.ndarray]:
    """Split the given leaves, all at once (array ops): at ``planes`` = (axes (k,), values (k,)), one
    per leaf, each value inside its leaf's box on its axis, or (None) at their midpoints
    (:func:`split_plane`).

    Returns (new tree, origin) with origin[l_new] = the old leaf whose box contains leaf l_new.
    Leaf l keeps id l (as its left child); right children get ids L, L+1, ... in the given order;
    the j-th split leaf's children are nodes M + 2j (left) and M + 2j + 1 (right).
    """
    ids = np.asarray([int(l) for l in leaf_ids], np.int64)
    if len(np.unique(ids)) != len(ids):
        raise ValueError("split_leaves: duplicate leaf ids")
    L, M, k = tree.num_leaves, tree.num_nodes, len(ids)
    bad = ids[(ids < 0) | (ids >= L)]
    if len(bad):
        raise ValueError(f"split_leaves: leaf id {int(bad[0])} out of range [0, {L})")
    f = {n: np.asarray(getattr(tree, n)) for n in ("lo", "hi", "axis", "split", "left", "right", "leaf", "node_depth",
                                                   "leaf_node")}
    n = f["leaf_node"][ids].astype(np.int64)
    lo, hi = f["lo"][n].astype(np.float32), f["hi"][n].astype(np.float32)
    r = np.arange(k)
    if planes is None:
        ax = np.argmax(hi - lo, axis=1)
        s = (lo[r, ax] + (hi[r, ax] - lo[r, ax]) * np.float32(0.5)).astype(np.float32)
    else:
        ax = np.asarray(planes[0], np.int64).reshape(k)
        s = np.asarray(planes[1], np.float32).reshape(k)
        if np.any((ax < 0) | (ax > 2)) or np.any((s < lo[r, ax]) | (s > hi[r, ax])):
            raise ValueError("split_leaves: a split plane lies outside its leaf's box")
    hl, lr = hi.copy(), lo.copy()
    hl[r, ax] = s
    lr[r, ax] = s
    left, right = M + 2 * r, M + 2 * r + 1
    new_r = L + r
    inter = lambda a, b: np.stack([a, b], axis=1).reshape((2 * k,) + np.shape(a)[1:])  # noqa: E731
    d = f["node_depth"][n] + 1
    out = {
        "lo": np.concatenate([f["lo"], inter(lo, lr)]), "hi": np.concatenate([f["hi"], inter(hl, hi)]),
        "axis": np.concatenate([f["axis"], np.full(2 * k, -1, np.int32)]),
        "split": np.concatenate([f["split"], np.zeros(2 * k, np.float32)]),
        "left": np.concatenate([f["left"], np.full(2 * k, -1, np.int32)]),
        "right": np.concatenate([f["right"], np.full(2 * k, -1, np.int32)]),
        "leaf": np.concatenate([f["leaf"], inter(ids, new_r).astype(np.int32)]),
        "node_depth": np.concatenate([f["node_depth"], inter(d, d).astype(np.int32)]),
        "leaf_node": np.concatenate([f["leaf_node"], right.astype(np.int32)]),
    }
    out["axis"][n], out["split"][n] = ax, s
    out["left"][n], out["right"][n], out["leaf"][n] = left, right, -1
    out["leaf_node"][ids] = left
    out = {key: v.astype(np.asarray(f[key]).dtype) for key, v in out.items()}
    depth = int(out["node_depth"][out["leaf_node"]].max())
    return KDTree(**out, depth=depth), np.concatenate([np.arange(L), ids]).astype(np.int32)


def uniform_tree(lo, hi, depth: int) -> KDTree:
    """A complete tree of the given depth (2**depth leaves), for tests and baselines."""
    t = root_tree(lo, hi)
    for _ in range(depth):
        t, _ = split_leaves(t, range(t.num_leaves))
    return t


class Descent(NamedTuple):
    """The node arrays a lookup descends (the :class:`KDTree` fields of the same names)."""

    axis: jax.Array
    split: jax.Array
    left: jax.Array
    right: jax.Array
    leaf: jax.Array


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


def _descent(tree: KDTree) -> Descent:
    return Descent(tree.axis, tree.split, tree.left, tree.right, tree.leaf)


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
    from both sides of a split plane (continuity). The device lookup uses per-zone lists instead
    (:func:`zone_tables`): ``ibox`` (L, 6) the inner boxes (ilo, ihi of :func:`inner_margins`),
    ``zcand`` (L * 27, Cz) and the candidates' boxes in one of two forms (exactly one is set):
    ``zramp`` (L * 27, 9, Cz) when every ramp is positive, ``zbox`` (L * 27, 9, Cz) otherwise."""

    lo: np.ndarray
    hi: np.ndarray
    delta: np.ndarray
    nbr: np.ndarray
    rlo: np.ndarray
    rhi: np.ndarray
    inner: tuple | None = None  # (ilo, ihi) of inner_margins
    ibox: np.ndarray | None = None
    zcand: np.ndarray | None = None
    zbox: np.ndarray | None = None
    zramp: np.ndarray | None = None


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
    t = BlendTable(lo, hi, delta, nbr, np.asarray(tree.lo[0], np.float32), np.asarray(tree.hi[0], np.float32))
    ilo, ihi = inner_margins(t)
    zcand, zbox, zramp = zone_tables(t, ilo, ihi)
    return t._replace(inner=(ilo, ihi), ibox=np.concatenate([ilo, ihi], axis=1), zcand=zcand, zbox=zbox, zramp=zramp)


def _smoothstep(t):
    t = jnp.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


ZONES = 27  # per leaf: 3 zones per axis (below the inner box, inside it, above it)


def zone_tables(table: BlendTable, ilo: np.ndarray, ihi: np.ndarray):
    """(zcand (L * 27, Cz) int32, zbox, zramp): per leaf and zone, the leaves whose support can reach
    a point of the zone (the leaf itself first, the others in ``nbr`` order, -1 padding) and their
    support boxes, component-major (L * 27, 9, Cz) float32 so that a point's candidates sit on the
    minor axis. When every ramp half-width delta is > 0, ``zramp`` holds per candidate and axis the
    ramp start a = lo - delta, end b = hi + delta and slope 1 / (2 delta) (the weight factor is
    smoothstep((p - a) / (2 delta)) * smoothstep((b - p) / (2 delta)), :func:`_zone_weights`: no
    division per point) and ``zbox`` is None; otherwise ``zbox`` holds (lo, hi, delta) (a delta of 0
    is the closed box's indicator) and ``zramp`` is None. A padding slot is a far-away box (weight 0).

    Along each axis a point of leaf l (clamped to the root box, so inside l's closed box) is in zone
    0 when p <= ilo, else 2 when p >= ihi, else 1 (:func:`zone_of`); the zones' closed boxes
    [lo, ilo], [ilo, ihi], [ihi, hi] (clipped to the leaf) hold every point sent there. A candidate
    enters a zone's list when its open support meets the zone's closed box (a closed box where its
    ramp is 0), so every leaf with a weight > 0 at a point is in the point's list: exact, and the
    lists are much shorter than ``nbr``'s because a point near one face never meets the neighbours
    across the others."""
    lo, hi, d, nbr = table.lo, table.hi, table.delta, table.nbr
    L, C = nbr.shape
    zl = np.stack([lo, np.maximum(lo, ilo), np.maximum(lo, ihi)], axis=1)  # (L, 3 zones, 3 axes)
    zh = np.stack([np.minimum(hi, ilo), np.minimum(hi, ihi), hi], axis=1)
    zi = np.stack(np.unravel_index(np.arange(ZONES), (3, 3, 3)), axis=1)  # (27, 3) zone per axis
    zlo = zl[:, zi, np.arange(3)]  # (L, 27, 3)
    zhi = zh[:, zi, np.arange(3)]
    c = np.maximum(nbr, 0)
    cl, ch, cd = lo[c][:, None], hi[c][:, None], d[c][:, None]  # (L, 1, C, 3)
    a, b = zlo[:, :, None], zhi[:, :, None]  # (L, 27, 1, 3)
    meets = np.where(cd > 0, (cl - cd < b) & (ch + cd > a), (cl <= b) & (ch >= a)).all(axis=3)
    meets &= (nbr >= 0)[:, None, :]
    meets[:, :, 0] = True  # the own leaf: always a pair (weight >= 1/8 in its closed box)
    counts = meets.sum(axis=2).reshape(-1)
    Cz = int(counts.max(initial=1))
    zcand = np.full((L * ZONES, Cz), -1, np.int32)
    r, k = np.nonzero(meets.reshape(L * ZONES, C))  # row-major: candidates keep their nbr order
    pos = np.arange(r.size) - np.searchsorted(r, r)
    zcand[r, pos] = nbr.reshape(L, 1, C).repeat(ZONES, axis=1).reshape(L * ZONES, C)[r, k]
    z = np.maximum(zcand, 0)
    far = np.r_[np.full(3, 3e38), np.full(3, -3e38), np.ones(3)].astype(np.float32)
    if np.all(d > 0):
        box = np.concatenate([lo[z] - d[z], hi[z] + d[z], 1.0 / (2.0 * d[z].astype(np.float64))], axis=2)
    else:
        box = np.concatenate([lo[z], hi[z], d[z]], axis=2)
    box = box.astype(np.float32)
    box[zcand < 0] = far
    box = np.ascontiguousarray(box.transpose(0, 2, 1))  # (L * 27, 9, Cz)
    return (zcand, None, box) if np.all(d > 0) else (zcand, box, None)


def _zone_weights(p, b, ramps: bool):
    """Unnormalised weights (n, Cz) of points p (n, 3) against their zone's candidate boxes b
    (n, 9, Cz) of :func:`zone_tables` (``ramps``: the zramp form, else the zbox form)."""
    q = p[:, :, None]
    if ramps:
        f = _smoothstep((q - b[:, 0:3]) * b[:, 6:9]) * _smoothstep((b[:, 3:6] - q) * b[:, 6:9])
    else:
        lo, hi, d = b[:, 0:3], b[:, 3:6], b[:, 6:9]
        safe = jnp.where(d > 0, 2.0 * d, 1.0)
        rise = jnp.where(d > 0, _smoothstep((q - (lo - d)) / safe), (q >= lo).astype(q.dtype))
        fall = jnp.where(d > 0, _smoothstep(((hi + d) - q) / safe), (q <= hi).astype(q.dtype))
        f = rise * fall
    return f[:, 0] * f[:, 1] * f[:, 2]


def zone_of(p, ib):
    """(...,) int32 zone (0..26) of clamped points p (..., 3) in leaves with inner boxes ib (..., 6)."""
    z = jnp.where(p <= ib[..., :3], 0, jnp.where(p >= ib[..., 3:], 2, 1))
    return z[..., 0] * 9 + z[..., 1] * 3 + z[..., 2]


BLEND_CHUNK = 4096  # boundary points per step of the weight loop; the loop runs only over the steps in use


def inner_margins(table: BlendTable) -> tuple[np.ndarray, np.ndarray]:
    """(ilo, ihi) (L, 3): a point of leaf l strictly inside [ilo[l], ihi[l]] is in no other leaf's
    support. Leaf boxes tile space, so a candidate c's support reaches into l only within delta[c, a]
    of l's face on *every* axis a that separates the two boxes: it suffices to widen one of those
    faces' margins. Each candidate widens the separating face where it reaches least (relative to
    l's extent), so a large diagonal neighbour does not widen a whole face for the sake of a corner."""
    lo, hi, d, nbr = table.lo, table.hi, table.delta, table.nbr
    c = np.maximum(nbr[:, 1:], 0)
    ok = (nbr[:, 1:] >= 0)[..., None]
    # an axis separates two boxes when one lies on the low (high) side of the other along it; an axis
    # where either box has no extent (a planar scene's root box) separates nothing: they coincide there
    solid = ((hi - lo) > 0)[:, None, :] & ((hi[c] - lo[c]) > 0)
    below = ok & solid & (hi[c] <= lo[:, None])  # (L, C-1, 3): candidate on the low side along the axis
    above = ok & solid & (lo[c] >= hi[:, None])
    ext = np.maximum(hi - lo, 1e-30)[:, None, :]
    cost = np.where(below | above, d[c] / ext, np.inf)  # (L, C-1, 3)
    pick = np.argmin(cost, axis=2)[..., None] == np.arange(3)  # the one face each candidate widens
    mlo = np.max(np.where(below & pick, d[c], 0.0), axis=1, initial=0.0)
    mhi = np.max(np.where(above & pick, d[c], 0.0), axis=1, initial=0.0)
    # a face nobody crosses (the root box's, where the walls of a room lie) bounds nothing
    ilo = np.where(mlo > 0, lo + mlo, -np.inf)
    ihi = np.where(mhi > 0, hi - mhi, np.inf)
    return ilo.astype(np.float32), ihi.astype(np.float32)


class ZoneArrays(NamedTuple):
    """The :class:`BlendTable` arrays the device blending reads: inner boxes ``ibox``, the zones'
    candidate boxes ``boxes`` (``zramp`` or ``zbox``) and candidates ``zcand``, the root box."""

    ibox: jax.Array
    boxes: jax.Array
    zcand: jax.Array
    rlo: jax.Array
    rhi: jax.Array


@partial(jax.jit, static_argnames=("depth",))
def _lookup_inner(descent: Descent, ibox, rlo, rhi, points, depth: int):
    """(leaf (N,), inside (N,) bool): each point's leaf (:func:`lookup`) and whether it lies strictly
    inside that leaf's inner box (ibox (L, 6) = ilo, ihi)."""
    lf = _lookup(*descent, points, depth=depth)
    p = jnp.clip(points, rlo, rhi)
    b = ibox[lf]
    return lf, jnp.all((p > b[:, :3]) & (p < b[:, 3:]), axis=1)


class DevicePairs(NamedTuple):
    """Leaf blending of N points on the device, static shapes (:func:`blend_pairs`): ``leaf`` (N,)
    each point's own leaf; the (point, leaf, weight) pairs in N + E slots: slot i < N is point i's
    own pair (leaf_of = L, i.e. no pair, for an inactive point), slots N.. the other leaves of the
    boundary points in point order (leaf_of = L where unused); ``boundary`` (scalar) the points
    weighed; ``extra`` (scalar) the other pairs found, which may exceed E (then the pairs beyond E
    are missing: the caller must check and redo with more room, never use the result)."""

    leaf: jax.Array
    row: jax.Array
    leaf_of: jax.Array
    weight: jax.Array
    boundary: jax.Array
    extra: jax.Array


@partial(jax.jit, static_argnames=("depth", "chunk", "extra_cap", "ramps"))
def _blend_pairs(descent: Descent, zones: ZoneArrays, points, active, depth: int, chunk: int, extra_cap: int,
                 ramps: bool):
    ibox, zbox, zcand, rlo, rhi = zones
    N = points.shape[0]
    L = ibox.shape[0]
    Cz = zcand.shape[1]
    lf, inside = _lookup_inner(descent, ibox, rlo, rhi, points, depth=depth)
    own_key = jnp.where(active, lf, L).astype(jnp.int32)
    if Cz == 1:  # no leaf's support reaches another: every point is alone
        z = jnp.zeros((), jnp.int32)
        return DevicePairs(lf, jnp.arange(N + extra_cap, dtype=jnp.int32).at[N:].set(N),
                           jnp.concatenate([own_key, jnp.full(extra_cap, L, jnp.int32)]),
                           jnp.concatenate([jnp.ones(N, points.dtype), jnp.zeros(extra_cap, points.dtype)]), z, z)
    boundary = active & ~inside
    nb = jnp.sum(boundary, dtype=jnp.int32)
    cap = -(-N // chunk) * chunk
    at, bidx = compaction(boundary, cap)  # boundary points first, in point order
    p_all = jnp.clip(points, rlo, rhi)
    lane = jnp.arange(chunk, dtype=jnp.int32)
    col = jnp.arange(1, Cz, dtype=jnp.int32)

    def step(i, carry):
        wts, keys, code, ne = carry
        r = jax.lax.dynamic_slice(bidx, (i * chunk,), (chunk,))
        ok = i * chunk + lane < nb
        rc = jnp.minimum(r, N - 1)
        p, lr = p_all[rc], lf[rc]
        key = lr * ZONES + zone_of(p, ibox[lr])
        w = _zone_weights(p, zbox[key], ramps)  # one row gather per point
        total = jnp.sum(w, axis=1, keepdims=True)
        # a lone weight equals the sum exactly: give it exactly 1 (XLA may divide by a reciprocal multiply)
        w = jnp.where(w == total, 1.0, w / total)
        wts = jax.lax.dynamic_update_slice(wts, w, (i * chunk, 0))
        keys = jax.lax.dynamic_update_slice(keys, key, (i * chunk,))
        # the other pairs (weight > 0) in point order, then candidate order: per point its count, an
        # exclusive scan over the chunk's points, the rank within the point's (Cz - 1) candidates
        m = ((w[:, 1:] > 0) & ok[:, None]).astype(jnp.int32)
        cnt = jnp.sum(m, axis=1)
        first = ne + jax.lax.associative_scan(jnp.add, cnt) - cnt
        within = [jnp.zeros_like(cnt)]
        for k in range(1, Cz - 1):  # Cz - 1 is small: unrolled adds, no reduce-window
            within.append(within[-1] + m[:, k - 1])
        pos = (first[:, None] + jnp.stack(within, axis=1)).reshape(-1)
        dst = jnp.where((m.reshape(-1) > 0) & (pos < extra_cap), pos, extra_cap)
        # each pair as one int32: its boundary slot times Cz plus its candidate column
        code = code.at[dst].set(((i * chunk + lane)[:, None] * Cz + col[None, :]).reshape(-1), mode="drop")
        return wts, keys, code, ne + jnp.sum(cnt)

    steps = (nb + chunk - 1) // chunk  # a traced trip count: the unused steps do not run
    init = (jnp.zeros((cap, Cz), points.dtype), jnp.zeros(cap, jnp.int32), jnp.full(extra_cap, -1, jnp.int32),
            jnp.int32(0))
    wts, keys, code, ne = jax.lax.fori_loop(0, steps, step, init)
    own_w = jnp.where(boundary, wts[jnp.clip(at, 0, cap - 1), 0], jnp.ones((), points.dtype))
    used = code >= 0
    j, c = jnp.where(used, code // Cz, 0), jnp.where(used, code % Cz, 0)
    return DevicePairs(lf, jnp.concatenate([jnp.arange(N, dtype=jnp.int32), jnp.where(used, bidx[j], N)]),
                       jnp.concatenate([own_key, jnp.where(used, zcand[keys[j], c], L)]),
                       jnp.concatenate([own_w, jnp.where(used, wts[j, c], 0.0)]), nb, ne)


def blend_pairs(tree: KDTree, table: BlendTable, points, active, extra_cap: int, chunk: int = BLEND_CHUNK) -> DevicePairs:
    """The :class:`DevicePairs` of ``points`` (N, 3) (device or host), of the points where ``active``
    (N,) bool: one jitted program (lookup, inner-box test, zone weights of the boundary points,
    compaction of their other pairs into ``extra_cap`` slots), no host round trip. Shapes depend on
    (N, extra_cap, the table) only; the cost of the weights on the number of boundary points."""
    ramps = table.zramp is not None
    zones = ZoneArrays(table.ibox, table.zramp if ramps else table.zbox, table.zcand, table.rlo, table.rhi)
    return _blend_pairs(_descent(tree), zones, jnp.asarray(points, jnp.float32), jnp.asarray(active, bool),
                        depth=tree.depth, chunk=int(chunk), extra_cap=int(extra_cap), ramps=ramps)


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
    (sorted indices; None: all), on the host: :func:`blend_pairs` with room for every pair
    (diagnostics and tests; the renderer keeps the pairs on the device). Exact: every leaf whose
    support contains a point is in its zone's list (no cap)."""
    points = jnp.asarray(points, jnp.float32)
    N = points.shape[0]
    active = np.ones(N, bool) if rows is None else np.isin(np.arange(N), np.asarray(rows))
    cap = max(1, N * (table.zcand.shape[1] - 1))
    d = jax.device_get(blend_pairs(tree, table, points, active, cap, chunk))
    if int(d.extra) > cap:  # pragma: no cover - the room holds every candidate of every point
        raise AssertionError(f"blend_lookup: {int(d.extra)} pairs for {cap} slots")
    own = np.flatnonzero(active)
    ext = N + np.arange(int(d.extra))
    keep = np.concatenate([own, ext])
    return BlendPairs(np.asarray(d.leaf), d.row[keep], d.leaf_of[keep].astype(np.int32), d.weight[keep],
                      int(d.boundary))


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
