"""Render-time leaf blending: points near a leaf boundary shaded by every leaf whose training box
holds them, with weights that sum to 1 (the scheme: rrf.model.partition's blending notes).

:func:`blend_slots` finds a frame's (point, leaf, weight) pairs and sorts them into per-leaf tiles
on the device in one jitted program; :func:`predict_slots` runs the tiles through the networks
(the grouped kernel's tiles, :mod:`rrf.model.ensemble.grouped`) and sums each point's weighted
outputs. :func:`predict_blended` does both for a batch of complete samples.
"""
from __future__ import annotations

import logging
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from frames.fusion import materialize
from rrf.model import partition
from rrf.model.ensemble.grouped import StaticPlan, Tiles, light_arrays, predict_grouped, static_plan, tile_outputs
from rrf.model.ensemble.model import LeafNets, RRFModel

_log = logging.getLogger(__name__)


class SlotPairs(NamedTuple):
    """The (point, leaf, weight) pairs of a blended frame as kernel arrays: each pair's slot in the
    tiles (n_tiles * tile for no pair), its row (N for no pair) and its weight."""

    slot: jax.Array
    row: jax.Array
    weight: jax.Array


@partial(jax.jit, static_argnames=("clip", "light_col", "chunk"))
def _blended_kernel(nets: LeafNets, tiles: Tiles, pairs: SlotPairs, X, lights, colors, clip, light_col, chunk):
    """Blended outputs (N, 3): each row's own pair (the first N pairs, in row order) gathered from
    its slot times its weight, plus the other pairs' weighted outputs summed into their rows (row N:
    no pair, dropped). A row whose only pair is its own, with weight 1, gets its slot's output
    exactly."""
    out = tile_outputs(nets, tiles, X, lights, colors, clip, light_col, chunk)
    N = X.shape[0]
    weighted = jnp.take(out, pairs.slot, axis=0, mode="fill", fill_value=0) * pairs.weight[:, None]  # (N + E, 3)
    return weighted[:N] + jax.ops.segment_sum(weighted[N:], pairs.row[N:], num_segments=N + 1)[:-1]


BLEND_WIDTH = 1.0  # render-time blend ramps, as a fraction of the training overlap (renderer default)
BLEND_ROOM = 2  # pair capacity of the blended plan, in rows: enough unless most points blend 2+ leaves
RANK_BLOCK = 32  # elements per block of the device counting sort (_stable_ranks)


def blend_plan(rows: int, num_leaves: int, room: int = BLEND_ROOM) -> StaticPlan:
    """The static plan of blended evaluation: room for ``room`` pairs per row, the unblended plan's
    tile (steps beyond the pairs in use are skipped, so the room costs index memory only)."""
    tile = static_plan(rows, num_leaves).tile
    return static_plan(int(rows) * int(room), num_leaves, tile)


def _stable_ranks(key, K: int):
    """(rank (P,), counts (K,)) of int keys in [0, K) (P a multiple of RANK_BLOCK): rank[i] = the
    elements before i with the same key, i.e. a stable counting sort's position within its key, on
    the device without a sort (XLA's CPU sort is far slower). Blocks of RANK_BLOCK: ranks inside a
    block by pairwise comparison, per-block key counts by a one-hot sum (both materialised: fused
    into their consumer they run slower), their exclusive prefix over blocks by an associative
    scan, read back by a flat gather."""
    b = RANK_BLOCK
    kb = key.reshape(-1, b)
    nb = kb.shape[0]
    before = jnp.arange(b)[None, :] < jnp.arange(b)[:, None]  # [i, j]: j before i
    within = jnp.sum((kb[:, :, None] == kb[:, None, :]) & before[None], axis=2, dtype=jnp.int32)
    hist = jnp.sum(kb[:, :, None] == jnp.arange(K, dtype=key.dtype)[None, None], axis=1, dtype=jnp.int32)
    within, hist = materialize((within, hist), key[0] + 1)  # keys are >= 0: a token > 0
    start = jax.lax.optimization_barrier(jax.lax.associative_scan(jnp.add, hist, axis=0) - hist)
    at = (jnp.arange(nb, dtype=key.dtype)[:, None] * K + kb).reshape(-1)
    return start.reshape(-1)[at] + within.reshape(-1), jnp.sum(hist, axis=0)


def _device_slots(leaf_of, row, L: int, tile: int, n_tiles: int, num_rows: int):
    """Device twin of :func:`grouped.grouping_indices` for (row, leaf) pairs (leaf_of == L: no pair):
    (src (n_tiles * tile,) row of each slot, num_rows for an empty one; tile_leaf (n_tiles,);
    n_used tiles; slot (P,) each pair's slot, n_tiles * tile for no pair). A leaf's pairs keep
    their order, so the layout equals the host grouping's slot for slot."""
    pad = -leaf_of.shape[0] % RANK_BLOCK
    key = jnp.concatenate([leaf_of, jnp.full(pad, L, leaf_of.dtype)])
    rank, counts = _stable_ranks(key, L + 1)
    rank = rank[: leaf_of.shape[0]]
    tiles_per = (counts[:L] + tile - 1) // tile
    ends = jnp.cumsum(tiles_per)
    n_used = ends[-1]
    ok = leaf_of < L
    slot = jnp.where(ok, (ends - tiles_per)[jnp.minimum(leaf_of, L - 1)] * tile + rank, n_tiles * tile)
    src = jnp.full(n_tiles * tile, num_rows, jnp.int32).at[slot].set(row, mode="drop")
    t = jnp.arange(n_tiles, dtype=jnp.int32)
    tile_leaf = jnp.where(t < n_used, jnp.searchsorted(ends, t, side="right"), 0).astype(jnp.int32)
    return src, tile_leaf, n_used.astype(jnp.int32), slot.astype(jnp.int32)


class BlendSlots(NamedTuple):
    """A frame's blended evaluation plan on the device (:func:`blend_slots`): the tiles
    (:func:`_device_slots`' src, tile_leaf, n_used), the (point, leaf, weight) pairs of
    :func:`partition.blend_pairs` as each pair's slot, row and weight (the N rows' own pairs first,
    then ``extra_cap`` others), the boundary points weighed and the extra pairs found (``extra`` >
    ``extra_cap`` means pairs are missing: :func:`predict_slots` then redoes the frame with more
    room), and the plan they were made for."""

    src: jax.Array
    tile_leaf: jax.Array
    n_used: jax.Array
    pair_slot: jax.Array
    pair_row: jax.Array
    pair_w: jax.Array
    boundary: jax.Array
    extra: jax.Array
    plan: StaticPlan
    extra_cap: int
    width: float


@partial(jax.jit, static_argnames=("chunk", "extra_cap", "tile", "n_tiles"))
def _blend_slots(tree, table, points, active, chunk: int, extra_cap: int, tile: int, n_tiles: int):
    d = partition.blend_pairs(tree, table, points, active, extra_cap, chunk)
    src, tile_leaf, n_used, slot = _device_slots(d.leaf_of, d.row, table.lo.shape[0], tile, n_tiles, points.shape[0])
    return src, tile_leaf, n_used, slot, d.row, d.weight, d.boundary, d.extra


def _device_table(table: partition.BlendTable) -> partition.BlendTable:
    """The table's arrays on the device once (the renderer passes them every frame)."""
    return jax.tree_util.tree_map(jnp.asarray, table)


def blend_slots(model: RRFModel, X, active, width: float = BLEND_WIDTH, room: int = BLEND_ROOM) -> BlendSlots:
    """The leaf-blended grouping of the rows of X (N, D) where ``active`` (N,) bool (only X's first
    three columns, the positions, are read: X may be just those), all on the device in one jitted
    program (lookup, boundary weights, pairs, counting sort into tiles): no host round trip before
    :func:`predict_slots`. Room for ``room`` pairs per row (:func:`blend_plan`);
    shapes depend on (N, room, the model) only, so frames of one size never recompile."""
    N = X.shape[0]
    plan = blend_plan(N, model.num_leaves, room)
    table = model_blend_table(model, width, device=True)
    extra_cap = plan.rows - N
    out = _blend_slots(model.tree, table, jnp.asarray(X)[:, :3], jnp.asarray(active, bool), chunk=partition.BLEND_CHUNK,
                       extra_cap=extra_cap, tile=plan.tile, n_tiles=plan.n_tiles)
    return BlendSlots(*out, plan=plan, extra_cap=extra_cap, width=float(width))


def predict_slots(model: RRFModel, X, slots: BlendSlots, active, lights=None, colors=None,
                  light_col: int = -1) -> np.ndarray:
    """Leaf-blended prediction (N, 3) on the host of the active rows of X (others 0) from
    :func:`blend_slots`. Only pairs with weight > 0 go through a network; a row whose only pair is
    its own leaf (weight 1) equals :func:`grouped.predict_rows`' output bit for bit. When the frame found
    more pairs than its room holds (``slots.extra`` > ``extra_cap``, read with the result), the frame
    is redone with the room it needs (one more compile, logged): no pair is ever dropped."""
    lights, colors = light_arrays(lights, colors)
    pred = _blended_kernel(model.nets, Tiles(slots.src, slots.tile_leaf, slots.n_used),
                           SlotPairs(slots.pair_slot, slots.pair_row, slots.pair_w), X, lights, colors,
                           clip=model.clip, light_col=light_col, chunk=slots.plan.chunk)
    out, extra = jax.device_get((pred, slots.extra))
    if int(extra) > slots.extra_cap:
        N = X.shape[0]
        room = -(-(N + int(extra)) // max(N, 1))
        _log.warning("leaf blending: %d extra pairs exceed the room of %d pairs per row; redoing the frame with "
                     "room %d (one more compile)", int(extra), slots.plan.rows // max(N, 1), room)
        again = blend_slots(model, X, active, slots.width, room)
        return predict_slots(model, X, again, active, lights, colors, light_col)
    return out


_BLEND_TABLES: dict = {}  # (id(tree), overlap, width, device) -> (tree, table): built once per model, not per frame


def model_blend_table(model: RRFModel, width: float = 1.0, device: bool = False) -> partition.BlendTable:
    """The model's :class:`partition.BlendTable`: ramps of ``width`` times its training overlap
    (``device``: its arrays on the device). Memoised per (tree, overlap, width): the renderer asks
    for it every frame (the entry keeps its tree alive, so an id is never reused while its entry
    exists; at most 8 entries are kept)."""
    key = (id(model.tree), float(model.overlap), float(width), bool(device))
    hit = _BLEND_TABLES.get(key)
    if hit is not None and hit[0] is model.tree:
        return hit[1]
    table = partition.blend_table(model.tree, model.overlap, width)
    if device:
        table = _device_table(table)
    if len(_BLEND_TABLES) >= 8:
        _BLEND_TABLES.clear()
    _BLEND_TABLES[key] = (model.tree, table)
    return table


def predict_blended(model: RRFModel, X, width: float = 1.0) -> jax.Array:
    """Leaf-blended prediction (N, 3) of complete samples X (N, D) (see partition's blending notes)."""
    X = jnp.asarray(X, jnp.float32)
    if X.shape[0] == 0:
        return jnp.zeros((0, 3), jnp.float32)
    active = np.ones(X.shape[0], bool)
    if width <= 0 or model.overlap <= 0:  # no ramps: every point alone in its leaf
        return predict_grouped(model, X)
    return jnp.asarray(predict_slots(model, X, blend_slots(model, X, active, width), active))
