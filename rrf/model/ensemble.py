"""The whole RRF: a kd-tree over position with one small network per leaf.

Fitting (:func:`fit_rrf`, configured by a :class:`FitConfig`) partitions adaptively, in rounds
(:class:`_AdaptiveFit`): train every new leaf (vmapped), measure each leaf's relative error, split
the leaves above the threshold, repeat. Prediction has a slow
per-sample gather reference (:func:`predict_gather`) and a grouped batched-matmul path
(:func:`predict_grouped`) for the renderer; :func:`predict_lights` sums several lights by
linearity (the networks are trained for one white unit-intensity point light).

Conventions: X columns follow ``model.attributes`` (position first, world units); outputs are
indirect linear RGB radiance for a unit light. Leaf error (the stopping rule) is rel_l2 =
||pred - ref|| / ||ref|| over the validation samples the tree assigns to the leaf (lookup, not
the expanded box), or over its training samples when it holds fewer than ``min_val_samples``
validation samples.

Noise floor (``FitConfig.noise_factor`` > 0, with ``fit_rrf(..., val_noise_var=)``): the validation
targets are Monte Carlo estimates y = s + e with per-sample variance var (estimated from a second
independent trace). Even the exact function s has the expected squared leaf error
sum(var) / sum(y^2) against them, so a leaf's floor is floor = sqrt(sum var / sum y^2) over the same
validation samples (``train.per_leaf_noise_floor``). A leaf with err <= noise_factor * floor stops
splitting: err^2 = floor^2 + bias^2 / sum(y^2) in expectation, so its remaining model error is at
most sqrt(noise_factor^2 - 1) times the noise, which a split cannot measurably reduce. Leaves whose
error is measured on training samples (too few validation samples) have no floor and follow the
threshold alone.
"""
from __future__ import annotations

import dataclasses
import logging
import functools
import math
import time
from functools import partial
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from frames.fusion import materialize
from rrf.model import features, mlp, normalize, partition, sharding, train

try:  # tqdm is a declared dependency; keep working without it
    from tqdm.auto import tqdm
except Exception:  # pragma: no cover
    tqdm = None

_log = logging.getLogger(__name__)


@partial(
    jax.tree_util.register_dataclass,
    data_fields=["tree", "params", "in_center", "in_scale", "out_mean", "out_scale"],
    meta_fields=["attributes", "hidden", "clip", "overlap"],
)
@dataclasses.dataclass(frozen=True)
class RRFModel:
    """A fitted RRF (a pytree; metadata static).

    tree: KDTree over position; params: stacked MLP parameters (rrf.model.mlp Flax variables with
    kernels (L, a, b) and biases (L, b));
    in_center, in_scale (L, D): x_n = clip((x - in_center) * in_scale, -clip, clip);
    out_mean (L, 3), out_scale (L,): radiance = net(x_n) * out_scale + out_mean;
    attributes: ((name, width), ...) of X's columns; hidden: hidden layer sizes; clip: input clip;
    overlap: each leaf trained on its box grown by this fraction of its extent per side (the region
    render-time leaf blending may use, :func:`blend_slots`; 0: no blending).
    """

    tree: partition.KDTree
    params: tuple
    in_center: np.ndarray
    in_scale: np.ndarray
    out_mean: np.ndarray
    out_scale: np.ndarray
    attributes: tuple
    hidden: tuple
    clip: float
    overlap: float = 0.0

    @property
    def num_leaves(self) -> int:
        return int(np.shape(self.out_scale)[0])

    @property
    def in_dim(self) -> int:
        return features.total_width(self.attributes)

    @property
    def num_params(self) -> int:
        """Network parameters over all leaves."""
        return self.num_leaves * mlp.num_params(self.in_dim, self.hidden)

    @property
    def model_bytes(self) -> int:
        """float32/int32 bytes of parameters, normalisation arrays and tree arrays."""
        norm = sum(int(np.prod(np.shape(a))) for a in (self.in_center, self.in_scale, self.out_mean, self.out_scale))
        return 4 * (self.num_params + norm) + self.tree.nbytes()

    def to_numpy(self) -> "RRFModel":
        return jax.tree_util.tree_map(np.asarray, self)


# ----------------------------------------------------------------------------------- prediction
def _net(params, x_n, precision=None):
    return mlp.apply(params, x_n, precision=precision)


@partial(jax.jit, static_argnames=("clip",))
def _gather_kernel(params, c, s, m, os, leaf, X, clip):
    def one(l, x):
        p = jax.tree_util.tree_map(lambda a: a[l], params)
        return _net(p, normalize.apply_inputs(x, c[l], s[l], clip)) * os[l] + m[l]

    return jax.vmap(one)(leaf, X)


def predict_gather(model: RRFModel, X) -> jax.Array:
    """Reference prediction (N, 3): per-sample leaf lookup and per-sample parameter gather."""
    X = jnp.asarray(X, jnp.float32)
    leaf = partition.lookup(model.tree, X[:, :3])
    return _gather_kernel(model.params, model.in_center, model.in_scale, model.out_mean,
                          model.out_scale, leaf, X, clip=model.clip)


def grouping_plan(leaf_counts: np.ndarray, tile: int | None = None,
                  tiles=(32, 64, 128, 256, 512, 1024), tile_overhead: int = 64) -> tuple[int, int]:
    """(tile, n_tiles) for grouped evaluation: each leaf's samples fill ceil(count / tile) tiles.

    Default tile: the candidate minimising padded rows + ``tile_overhead`` rows per tile (the
    per-tile weight gather), so a big leaf takes several tiles and small leaves waste little.
    n_tiles is rounded up (< 12.5 % waste) to limit recompiles. A real-time loop uses
    :func:`static_plan` instead, whose shapes do not depend on the frame's content.
    """
    c = np.asarray(leaf_counts, np.int64)
    if tile is None:
        cost = [np.sum(-(-c // t)) * (t + tile_overhead) for t in tiles]
        tile = tiles[int(np.argmin(cost))]
    n_tiles = int(np.sum(-(-c // tile)))
    return int(tile), train.round_up(max(n_tiles, 1), minimum=4, bits=4)


class StaticPlan(NamedTuple):
    """Content-independent shapes of grouped evaluation for up to ``rows`` samples of an L-leaf model.

    tile: samples per tile; n_tiles: a multiple of ``chunk`` that holds any assignment of ``rows``
    samples to L leaves (sum_l ceil(c_l / tile) <= ceil(rows / tile) + min(L, rows)); chunk: tiles
    per step of the kernel's loop. Steps holding only empty tiles are skipped at run time
    (``lax.cond``), so the padding costs index memory, not network evaluations.
    """

    rows: int
    tile: int
    n_tiles: int
    chunk: int


def static_plan(rows: int, num_leaves: int, tile: int | None = None) -> StaticPlan:
    """The :class:`StaticPlan` for a frame of ``rows`` pixels (rows = H * W). Default tile: the
    :func:`grouping_plan` choice for the pixels spread evenly over the leaves (a function of
    (rows, L) only, so every frame of a size and model shares one compiled kernel). Memoised: the
    renderer asks for it every frame."""
    return _static_plan(max(int(rows), 1), max(int(num_leaves), 1), None if tile is None else int(tile))


@functools.lru_cache(maxsize=256)
def _static_plan(rows: int, L: int, tile: int | None) -> StaticPlan:
    if tile is None:
        tile, _ = grouping_plan(np.full(L, -(-rows // L)))
    tile = int(tile)
    bound = -(-rows // tile) + min(L, rows)
    chunk = max(1, min(CHUNK_SAMPLES // tile, 1 << max(0, (bound // 4).bit_length() - 1)))
    return StaticPlan(rows, tile, -(-bound // chunk) * chunk, chunk)


def _sorted_slots(leaf: np.ndarray, L: int, tile: int, n_tiles: int):
    """(order, flat, tile_leaf, tiles_per): the stable leaf order of the samples, the bucket slot of
    the k-th sorted sample, each tile's leaf and each leaf's tile count (see grouping_indices)."""
    N = leaf.shape[0]
    order = np.argsort(leaf.astype(np.uint16) if L <= 65536 else leaf, kind="stable").astype(np.int32)
    counts = np.bincount(leaf, minlength=L)
    tiles_per = -(-counts // tile)
    if int(tiles_per.sum()) > n_tiles:
        raise ValueError(f"grouping needs {int(tiles_per.sum())} tiles of {tile}, the plan holds {n_tiles}")
    tile_start = np.cumsum(tiles_per) - tiles_per
    leaf_start = np.cumsum(counts) - counts
    flat = np.arange(N, dtype=np.int32) + np.repeat((tile_start * tile - leaf_start).astype(np.int32), counts)
    tile_leaf = np.zeros(n_tiles, np.int32)
    tl = np.repeat(np.arange(L, dtype=np.int32), tiles_per)
    tile_leaf[: len(tl)] = tl
    return order, flat, tile_leaf, tiles_per


def grouping_indices(leaf: np.ndarray, L: int, tile: int, n_tiles: int, rows: np.ndarray | None = None,
                     num_rows: int | None = None):
    """Host-side grouping (numpy): (src (n_tiles * tile,) sample index of each bucket slot, N for
    an empty slot; dst (N,) slot of each sample; tile_leaf (n_tiles,) leaf of each tile).
    Samples of a leaf keep their order; a stable radix sort on uint16 ids keeps this cheap. A
    leaf's tiles are consecutive, so the k-th sorted sample of leaf l sits at slot
    ``tile_start[l] * tile + k``: one shift per leaf, no division (~4 ms for 250k samples).

    With ``rows`` (sorted int indices into a matrix of ``num_rows`` rows, e.g. a frame's hit
    pixels) only those rows are grouped (``leaf`` holds their leaves): src then indexes the
    matrix (``num_rows`` for an empty slot) and dst has ``num_rows`` entries, 0 for rows not
    grouped (their outputs are meaningless)."""
    leaf = np.asarray(leaf)
    N = leaf.shape[0]
    order, flat, tile_leaf, _ = _sorted_slots(leaf, L, tile, n_tiles)
    if rows is None:
        src = np.full(n_tiles * tile, N, np.int32)
        src[flat] = order
        dst = np.empty(N, np.int32)
        dst[order] = flat
        return src, dst, tile_leaf
    rows = np.asarray(rows, np.int32)
    src = np.full(n_tiles * tile, num_rows, np.int32)
    src[flat] = rows[order]
    dst = np.zeros(num_rows, np.int32)
    dst[rows[order]] = flat
    return src, dst, tile_leaf


def _tiles_mlp(params, tile_leaf, x_n, precision=None):
    """Batched MLP over tiles, features-major: x_n (T, D, K) -> (T, out, K), per-tile gathered
    weights. Samples on the minor axis: XLA's CPU matmuls of (H, D) x (D, K) with small D, H run
    ~1.5x faster than (K, D) x (D, H) (measured on 2 cores)."""
    h = x_n
    stack = mlp.layers(params)  # the stacked kernels and biases, read directly
    for i, (W, b) in enumerate(stack):
        h = jnp.einsum("tdh,tdk->thk", W[tile_leaf], h, precision=precision) + b[tile_leaf][:, :, None]
        if i < len(stack) - 1:
            h = jnp.tanh(h)
    return h


CHUNK_SAMPLES = 16384  # samples per step of the grouped kernel: its activations stay in cache (4096-65536 measured alike)


@partial(jax.jit, static_argnames=("clip", "light_col", "chunk"))
def _grouped_kernel(params, c, s, m, os, src, dst, tile_leaf, n_used, X, lights, colors, clip, light_col, chunk):
    """Per-sample outputs (N, 3) of :func:`_tile_outputs`: each sample's slot gathered back (dst)."""
    return _tile_outputs(params, c, s, m, os, src, tile_leaf, n_used, X, lights, colors, clip, light_col, chunk)[dst]


@partial(jax.jit, static_argnames=("clip", "light_col", "chunk"))
def _blended_kernel(params, c, s, m, os, src, tile_leaf, n_used, pair_slot, pair_row, pair_w, X, lights, colors, clip,
                    light_col, chunk):
    """Blended outputs (N, 3): each row's own pair (the first N pairs, in row order) gathered from
    its slot times its weight, plus the other pairs' weighted outputs summed into their rows (row N:
    no pair, dropped). A row whose only pair is its own, with weight 1, gets its slot's output
    exactly."""
    out = _tile_outputs(params, c, s, m, os, src, tile_leaf, n_used, X, lights, colors, clip, light_col, chunk)
    N = X.shape[0]
    weighted = jnp.take(out, pair_slot, axis=0, mode="fill", fill_value=0) * pair_w[:, None]  # (N + E, 3)
    return weighted[:N] + jax.ops.segment_sum(weighted[N:], pair_row[N:], num_segments=N + 1)[:-1]


def _tile_outputs(params, c, s, m, os, src, tile_leaf, n_used, X, lights, colors, clip, light_col, chunk):
    """Gather X into (n_tiles, D, tile) buckets (src), batched per-tile MLP; the slot outputs
    (n_tiles * tile, 3) (empty and skipped slots 0).
    light_col < 0: X is complete. Otherwise X lacks the light columns, which are inserted at
    column ``light_col`` for each light k and the outputs summed with weights colors[k]; when the
    networks take 7 columns more than X (``to_light`` follows the light), the 4 derived columns are
    computed there from the positions and light k (:func:`features.to_light`).

    The tiles go through the network ``chunk`` tiles at a time (lax.map, ~CHUNK_SAMPLES
    samples), so each layer's activations stay in cache instead of streaming the whole frame's
    (20, N) arrays through memory once per layer and activation: ~1.6x faster on 2 CPU cores
    (512x512 frame). Steps at or beyond ``n_used`` (a traced int32: the tiles in use, which come
    first) are skipped by ``lax.cond``: their outputs are zeros, so padded plans cost no
    evaluations. Shapes depend only on (N, D, n_tiles, tile, K): a frame's content (hit pixels,
    leaves hit) never recompiles it."""
    N, D = X.shape
    n_tiles = tile_leaf.shape[0]
    tile = src.shape[0] // n_tiles
    if light_col >= 0 and c.shape[1] - D not in (3, 3 + features.WIDTHS["to_light"]):
        raise ValueError(f"X has {D} columns without the light, the networks take {c.shape[1]}")
    derived = light_col >= 0 and c.shape[1] - D == 3 + features.WIDTHS["to_light"]

    def net(xb, tl):
        cc, ss = c[tl][:, :, None], s[tl][:, :, None]
        mm, oo = m[tl][:, :, None], os[tl][:, None, None]

        def run(x):
            return _tiles_mlp(params, tl, normalize.apply_inputs(x, cc, ss, clip)) * oo + mm

        if light_col < 0:
            return run(xb)

        def body(acc, lc):
            lp, col = lc
            block = [jnp.broadcast_to(lp[None, :, None], (chunk, 3, tile))]
            if derived:  # to_light after the light: from the positions (always columns 0:3) and lp
                block.append(features.to_light(xb[:, 0:3], lp[None, :, None], xp=jnp, axis=1))
            x = jnp.concatenate([xb[:, :light_col], *block, xb[:, light_col:]], axis=1)
            return acc + run(x) * col[None, :, None], None

        acc, _ = jax.lax.scan(body, jnp.zeros((chunk, 3, tile), X.dtype), (lights, colors))
        return acc

    def one(args):
        i, sb, tl = args  # step index, (chunk * tile,) slots, (chunk,) leaves
        def active(_):
            xb = jnp.take(X, sb, axis=0, mode="fill", fill_value=0).reshape(chunk, tile, D).transpose(0, 2, 1)
            return net(xb, tl)
        return jax.lax.cond(i * chunk < n_used, active, lambda _: jnp.zeros((chunk, 3, tile), X.dtype), None)

    nc = n_tiles // chunk
    out = jax.lax.map(one, (jnp.arange(nc, dtype=jnp.int32), src.reshape(nc, chunk * tile), tile_leaf.reshape(nc, chunk)))
    return out.reshape(n_tiles, 3, tile).transpose(0, 2, 1).reshape(-1, 3)


def _no_lights(lights, colors):
    if lights is None:
        return jnp.zeros((0, 3), jnp.float32), jnp.zeros((0, 3), jnp.float32)
    return lights, colors


def _grouped(model, X, leaf, tile, lights=None, colors=None, light_col=-1):
    leaf = np.asarray(leaf)
    L = model.num_leaves
    tile, n_tiles = grouping_plan(np.bincount(leaf, minlength=L), tile)
    src, dst, tile_leaf = grouping_indices(leaf, L, tile, n_tiles)
    lights, colors = _no_lights(lights, colors)
    chunk = math.gcd(n_tiles, max(1, CHUNK_SAMPLES // tile))
    return _grouped_kernel(model.params, model.in_center, model.in_scale, model.out_mean, model.out_scale,
                           src, dst, tile_leaf, np.int32(n_tiles), X, lights, colors, clip=model.clip,
                           light_col=light_col, chunk=chunk)


def predict_rows(model: RRFModel, X, leaf_rows: np.ndarray, rows: np.ndarray, plan: StaticPlan,
                 lights=None, colors=None, light_col: int = -1) -> jax.Array:
    """Grouped prediction (N, 3) at the given rows of X (N = plan.rows), with static shapes.

    X (N, D) holds every pixel of a frame (rows not in ``rows`` are ignored; their outputs are
    meaningless); rows (n,) sorted indices of the pixels to shade, leaf_rows (n,) their leaves.
    All array shapes come from ``plan`` and X, never from n or the leaves hit, so a sequence of
    frames of one size compiles the kernel once per number of lights.
    """
    if X.shape[0] != plan.rows:
        raise ValueError(f"X has {X.shape[0]} rows, the plan was made for {plan.rows}")
    src, dst, tile_leaf = grouping_indices(leaf_rows, model.num_leaves, plan.tile, plan.n_tiles, rows=rows,
                                           num_rows=plan.rows)
    n_used = int(np.sum(-(-np.bincount(np.asarray(leaf_rows), minlength=model.num_leaves) // plan.tile)))
    lights, colors = _no_lights(lights, colors)
    return _grouped_kernel(model.params, model.in_center, model.in_scale, model.out_mean, model.out_scale,
                           src, dst, tile_leaf, np.int32(n_used), X, lights, colors, clip=model.clip,
                           light_col=light_col, chunk=plan.chunk)


#: Smallest share of a sample's luminance a channel's relative weight divides by (FitConfig.relative_channels):
#: a channel below it changes the colour's chromaticity by less than its own relative error times 0.1.
RELATIVE_CHANNEL_MIN = 0.1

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
    the device without a sort (XLA's CPU sort of 131k keys costs ~7 ms). Blocks of RANK_BLOCK:
    ranks inside a block by pairwise comparison, per-block key counts by a one-hot sum (both
    materialised: fused into their consumer they ran ~2x slower), their exclusive prefix over
    blocks by an associative scan, read back by a flat gather (~1.2 ms for 74k keys on 2 cores)."""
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
    """Device twin of :func:`grouping_indices` for (row, leaf) pairs (leaf_of == L: no pair):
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
    its own leaf (weight 1) equals :func:`predict_rows`' output bit for bit. When the frame found
    more pairs than its room holds (``slots.extra`` > ``extra_cap``, read with the result), the frame
    is redone with the room it needs (one more compile, logged): no pair is ever dropped."""
    lights, colors = _no_lights(lights, colors)
    pred = _blended_kernel(model.params, model.in_center, model.in_scale, model.out_mean, model.out_scale,
                           slots.src, slots.tile_leaf, slots.n_used, slots.pair_slot, slots.pair_row, slots.pair_w, X,
                           lights, colors, clip=model.clip, light_col=light_col, chunk=slots.plan.chunk)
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


def predict_grouped(model: RRFModel, X, tile: int | None = None) -> jax.Array:
    """Prediction (N, 3) by grouping samples into per-leaf tiles and batched matmuls.

    Leaf lookup (jitted); the leaf ids come to the host, which plans the tiles and the bucket
    indices (numpy radix sort, ~1 ms per 65k samples); the jitted kernel gathers X into
    (n_tiles, tile, D) buckets, runs one einsum per layer with per-tile weights, gathers back.
    """
    X = jnp.asarray(X, jnp.float32)
    if X.shape[0] == 0:
        return jnp.zeros((0, 3), jnp.float32)
    leaf = partition.lookup(model.tree, X[:, :3])
    return _grouped(model, X, leaf, tile)


def predict_lights(model: RRFModel, X_without_light, light_positions, light_colors,
                   tile: int | None = None) -> jax.Array:
    """Indirect radiance (N, 3) for K point lights: sum_k colors[k] * Phi(x with light k).

    X_without_light has the columns of ``features.without(model.attributes, "light")`` (no
    ``to_light`` either: the kernel derives it per light);
    light_positions (K, 3) world units; light_colors (K, 3) RGB intensity relative to the unit
    white light the model was trained with.
    """
    names = [n for n, _ in model.attributes]
    if "light" not in names:
        raise ValueError("model has no 'light' attribute (trained for a fixed light); use predict_grouped")
    col, _ = features.light_block(model.attributes)
    X = jnp.asarray(X_without_light, jnp.float32)
    want = features.total_width(features.without(model.attributes, "light"))
    if X.shape[1] != want:
        raise ValueError(f"X_without_light has {X.shape[1]} columns, expected {want}")
    lights = jnp.asarray(light_positions, jnp.float32).reshape(-1, 3)
    colors = jnp.asarray(light_colors, jnp.float32).reshape(-1, 3)
    if lights.shape != colors.shape:
        raise ValueError(f"{lights.shape[0]} light positions but {colors.shape[0]} colours")
    if X.shape[0] == 0:
        return jnp.zeros((0, 3), jnp.float32)
    leaf = partition.lookup(model.tree, X[:, :3])
    return _grouped(model, X, leaf, tile, lights, colors, light_col=col)


# --------------------------------------------------------------------------------------- fitting
OPTIMIZERS = ("lm", "adam")


@dataclasses.dataclass(frozen=True)
class FitConfig:
    """How :func:`fit_rrf` partitions and trains (the stopping rule is in the module docstring).

    Network and optimiser:
      hidden: hidden-layer widths, e.g. (20, 10); or several candidates, e.g. ((6,), (20, 10)),
        tried with the fewest parameters first until one meets the target on every leaf.
      optimizer: "lm" (Levenberg-Marquardt, full batch) or "adam".
      lm_iterations: LM iterations per round; lm_kwargs: further ``train.lm_train`` keywords.
      adam_steps, adam_lr, adam_batch: Adam steps per round, learning rate (normalised output
        units), minibatch size (None: full batch).
      relative_floor: 0: every sample weighs alike (MSE in the leaf's output units); > 0: a warm-started
        leaf weighs each sample by 1 / (s^2 + (relative_floor * mean s)^2), s the start network's
        predicted luminance there (a relative error, its denominator free of the sample's own noise).
      relative_channels: with relative_floor > 0, weigh each output channel by its own relative error
        instead, 1 / (s_c^2 + (relative_floor * mean s_c)^2), s_c = max(the start network's channel c,
        RELATIVE_CHANNEL_MIN x its luminance): a dim channel of a saturated colour (green and blue on a
        red wall) is fitted to about the same relative accuracy as the bright one, where a luminance
        weight lets its error set the colour's hue; a channel far below the luminance (an albedo of 0
        in it) weighs as one at that fraction, not as an exact zero that would take over the fit.
    Partitioning:
      error_threshold: a leaf whose rel_l2 exceeds it is split (0.05 = 5 %).
      noise_factor: a leaf whose validation rel_l2 is at most this factor times its noise floor
        (module docstring) is not split either; 0 switches the rule off. > 0 needs ``val_noise_var``
        in :func:`fit_rrf`; a factor below 1 stops only leaves that beat the noise by chance.
      min_samples: training samples each child's expanded box must hold for a split (None: the
        network's parameter count).
      max_depth, max_leaves: limits of the kd-tree.
      overlap: a leaf trains on its box grown by this fraction of its extent on each side.
      bounds: root box ((x0, y0, z0), (x1, y1, z1)), world units; None: the bounding box of the
        training positions.
      max_samples_per_leaf: a leaf trains on a seeded random subset of at most this many samples
        (None or 0: all).
      min_val_samples: validation samples a leaf needs for its error to be measured on them (else
        on its training samples).
      warm_start: children start from their parent's function, exactly reparametrised.
      keep_better: with warm_start, a child whose trained network has a larger error than that
        start keeps the start (guards against overfitting small leaves).
    Normalisation (rrf.model.normalize): output_norm "standardize" or "linear"; rel_floor: floor
      of the input half-extents relative to the data's range; clip: normalised inputs are clipped
      to [-clip, clip].
    seed: root of every random draw (initial weights, minibatches, leaf subsets).
    devices: None (one device), n (the first n JAX devices) or a list of devices: each round's
      leaf training is sharded over them along the leaf axis (rrf.model.sharding); the same fit up
      to float32 rounding, so not part of :meth:`fit_key`.
    """

    hidden: tuple = mlp.DEFAULT_HIDDEN
    optimizer: str = "lm"
    error_threshold: float = 0.05
    noise_factor: float = 0.0
    min_samples: int | None = None
    max_depth: int = 10
    max_leaves: int = 256
    overlap: float = 0.1
    max_samples_per_leaf: int | None = 8192
    lm_iterations: int = 100
    lm_kwargs: dict = dataclasses.field(default_factory=dict)
    adam_steps: int = 2000
    adam_lr: float = 1e-2
    adam_batch: int | None = None
    relative_floor: float = 0.0
    relative_channels: bool = False
    warm_start: bool = True
    keep_better: bool = True
    bounds: tuple | None = None
    output_norm: str = "standardize"
    rel_floor: float = 1e-3
    clip: float = normalize.DEFAULT_CLIP
    min_val_samples: int = 16
    seed: int = 0
    devices: object = None

    def __post_init__(self):
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"unknown optimizer '{self.optimizer}' (lm|adam)")
        if not self.candidates():
            raise ValueError(f"hidden must be a list of widths or of width lists, got {self.hidden!r}")
        if not (np.isfinite(self.noise_factor) and self.noise_factor >= 0):
            raise ValueError(f"noise_factor must be >= 0 (0: off), got {self.noise_factor}")
        if not (np.isfinite(self.relative_floor) and self.relative_floor >= 0):
            raise ValueError(f"relative_floor must be >= 0 (0: plain MSE), got {self.relative_floor}")
        object.__setattr__(self, "lm_kwargs", dict(self.lm_kwargs or {}))

    def candidates(self) -> list[tuple[int, ...]]:
        """The network sizes as a list of width tuples (in the given order)."""
        h = self.hidden
        if len(h) and np.isscalar(h[0]):
            return [tuple(int(u) for u in h)]
        return [tuple(int(u) for u in c) for c in h]

    def fit_key(self) -> dict:
        """The fields that decide the fitted model (all but ``devices``), for cache and resume keys;
        ``relative_floor`` and ``relative_channels`` only when set (keys of fits made before they
        existed stay valid)."""
        unset = {"relative_floor": self.relative_floor == 0.0, "relative_channels": not self.relative_channels}
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if f.name != "devices" and not unset.get(f.name, False)}


def _take(params, i):
    return jax.tree_util.tree_map(lambda a: np.asarray(a[i]), params)


def _stack(plist):
    return jax.tree_util.tree_map(lambda *a: np.stack(a), *plist)


class _AdaptiveFit:
    """One network size's adaptive fit: the per-leaf state between rounds and the round's steps
    (:meth:`train_new_leaves`, :meth:`measure`, :meth:`choose_splits`, :meth:`split`).

    Leaf l's host state: params[l] (one network), norms[l] = (in_center, in_scale, out_mean,
    out_scale); ``to_train`` lists the leaves (re)trained next round, ``parent[l]`` their warm start
    (parent params, parent norms) or None; ``final[l]`` marks a leaf that fails but may not split.
    """

    def __init__(self, X, Y, Xv, Yv, attributes, hidden, size_idx: int, cfg: FitConfig, init_model, Vv=None):
        self.X, self.Y, self.Xv, self.Yv, self.Vv = X, Y, Xv, Yv, Vv
        self.attributes, self.hidden, self.size_idx, self.cfg = attributes, hidden, size_idx, cfg
        self.pos = X[:, :3]
        if init_model is not None:
            self.tree = init_model.tree
            rlo, rhi = np.asarray(self.tree.lo[0], np.float64), np.asarray(self.tree.hi[0], np.float64)
        else:
            if cfg.bounds is None:
                rlo, rhi = self.pos.min(0).astype(np.float64), self.pos.max(0).astype(np.float64)
            else:
                rlo, rhi = np.asarray(cfg.bounds[0], np.float64), np.asarray(cfg.bounds[1], np.float64)
            self.tree = partition.root_tree(rlo, rhi)
        self.pad = 1e-6 * float(np.max(rhi - rlo)) + 1e-12  # box padding, world units
        self.floor = normalize.input_floor(X, attributes, rlo, rhi, cfg.rel_floor)
        self.out_floor = 1e-3 * float(np.std(Y)) + 1e-12
        self.D = X.shape[1]
        self.min_samples = mlp.num_params(self.D, hidden) if cfg.min_samples is None else cfg.min_samples
        root_key = jax.random.fold_in(jax.random.PRNGKey(cfg.seed), size_idx)
        self.k_init, self.k_batch = jax.random.fold_in(root_key, 0), jax.random.fold_in(root_key, 1)
        if init_model is not None:
            m = init_model.to_numpy()
            self.params = [_take(m.params, i) for i in range(m.num_leaves)]
            self.norms = [(m.in_center[i], m.in_scale[i], m.out_mean[i], m.out_scale[i]) for i in range(m.num_leaves)]
            self.to_train, self.parent = [], {}
        else:
            self.params, self.norms = [None], [None]
            self.to_train, self.parent = [0], {0: None}
        self.final = np.zeros(len(self.params), bool)
        self.limit = [""] * len(self.params)  # the tree limit that made a failing leaf final, per leaf
        self.cached: dict[int, np.ndarray] = {}  # training-sample indices of new children
        self.train_loss = np.full(len(self.params), np.nan)
        self.rounds: list[dict] = []
        self.timings = {"train_s": 0.0, "eval_s": 0.0, "data_s": 0.0}
        self.round, self.reverted = 0, 0

    def members(self, lo, hi) -> np.ndarray:
        """Training-sample indices inside the box [lo, hi] expanded by the overlap."""
        elo, ehi = partition.expand_boxes(lo, hi, self.cfg.overlap, self.pad)
        return np.flatnonzero(partition.in_box(self.pos, elo, ehi))

    def assemble(self, params=None) -> RRFModel:
        return _assemble(self.tree, self.params if params is None else params, self.norms, self.attributes,
                         self.hidden, self.cfg.clip, self.cfg.overlap)

    def leaf_errors(self, model) -> dict:
        return _leaf_errors(model, self.X, self.Y, self.Xv, self.Yv, self.cfg.min_val_samples, self.Vv)

    def within_noise(self, ev: dict) -> np.ndarray:
        """(L,) bool: the leaf's error is within noise_factor of its noise floor (never with the rule off)."""
        f = self.cfg.noise_factor
        floor = ev["floor"]
        return (f > 0) & np.isfinite(floor) & (ev["err"] <= f * np.where(np.isfinite(floor), floor, 0.0))

    def meets_target(self, ev: dict) -> np.ndarray:
        """(L,) bool: below the error threshold or within the noise."""
        return (ev["err"] <= self.cfg.error_threshold) | self.within_noise(ev)

    # ---- round step 1
    def _leaf_problem(self, l: int, llo, lhi):
        """Normalised training data, norms and initial network of leaf l."""
        cfg, X, Y = self.cfg, self.X, self.Y
        node = int(self.tree.leaf_node[l])
        idx = self.cached.pop(l, None)
        if idx is None:
            idx = self.members(llo[l], lhi[l])
        if cfg.max_samples_per_leaf and len(idx) > cfg.max_samples_per_leaf:
            rng = np.random.default_rng([cfg.seed, self.size_idx, node])
            idx = np.sort(rng.choice(idx, cfg.max_samples_per_leaf, replace=False))
        elo, ehi = partition.expand_boxes(llo[l], lhi[l], cfg.overlap, self.pad)
        c, s = normalize.leaf_input_norm(X[idx], elo, ehi, self.floor)
        om, os = normalize.leaf_output_norm(Y[idx], cfg.output_norm, self.out_floor)
        x = np.clip((X[idx] - c) * s, -cfg.clip, cfg.clip).astype(np.float32)
        y = ((Y[idx] - om) / os).astype(np.float32)
        pl = self.parent.get(l)
        if cfg.warm_start and pl is not None:
            pc, ps, pm, pos_ = pl[1]
            init = mlp.reparametrize(pl[0], ps / s, (c - pc) * ps, pos_ / os, (pm - om) / os)
        else:
            init = mlp.init(jax.random.fold_in(self.k_init, node), self.D, self.hidden)
        w = None
        if cfg.relative_floor > 0 and cfg.warm_start and pl is not None:
            start = np.maximum(np.asarray(mlp.apply(init, x), np.float64) * os + om, 0.0)  # (n, 3)
            lum = start.mean(-1)
            s_ = lum
            if cfg.relative_channels:  # a channel counts as at least RELATIVE_CHANNEL_MIN of the luminance
                s_ = np.maximum(start, RELATIVE_CHANNEL_MIN * lum[:, None])
            w = 1.0 / (s_ ** 2 + (cfg.relative_floor * np.maximum(s_.mean(0), 1e-12)) ** 2)
            w = (w / w.mean()).astype(np.float32)
        return x, y, (c, s, om, os), init, w

    def train_new_leaves(self) -> tuple[float, int, list]:
        """Train the leaves of ``to_train`` together (vmapped or sharded); returns (train seconds,
        training samples, their initial networks)."""
        cfg, to_train = self.cfg, self.to_train
        if not to_train:
            return 0.0, 0, []
        t0 = time.perf_counter()
        llo, lhi = self.tree.leaf_boxes()
        Xs, Ys, Ws, new_norms, inits = [], [], [], [], []
        for l in to_train:
            x, y, norm, init, w = self._leaf_problem(l, llo, lhi)
            Xs.append(x)
            Ys.append(y)
            Ws.append(np.ones(len(x), np.float32) if w is None else w)
            new_norms.append(norm)
            inits.append(init)
        Lt = train.round_up(len(to_train), minimum=1)
        data = train.pad_leaves(Xs, Ys, num_leaves=Lt, Ws=Ws)
        p0 = jax.tree_util.tree_map(jnp.asarray, _stack(inits + [inits[0]] * (Lt - len(to_train))))
        t1 = time.perf_counter()
        self.timings["data_s"] += t1 - t0
        devices = cfg.devices
        if cfg.optimizer == "lm":
            lm_train = train.lm_train if devices is None else partial(sharding.lm_train, devices=devices)
            st = lm_train(train.lm_init(p0), data, iterations=cfg.lm_iterations, **cfg.lm_kwargs)
        else:
            nodes = np.array([int(self.tree.leaf_node[l]) for l in to_train] + [0] * (Lt - len(to_train)))
            keys = jax.vmap(lambda n: jax.random.fold_in(self.k_batch, n))(jnp.asarray(nodes))
            adam_train = train.adam_train if devices is None else partial(sharding.adam_train, devices=devices)
            st = adam_train(train.adam_init(p0), data, keys, steps=cfg.adam_steps, lr=cfg.adam_lr,
                            batch_size=cfg.adam_batch)
        tl = np.asarray(train.leaf_losses(st.params, data.X, data.Y, data.W))
        pnew = jax.tree_util.tree_map(np.asarray, st.params)
        dt = time.perf_counter() - t1
        self.timings["train_s"] += dt
        for j, l in enumerate(to_train):
            self.params[l] = _take(pnew, j)
            self.norms[l] = new_norms[j]
            self.train_loss[l] = tl[j]
        return dt, int(data.count.sum()), inits

    # ---- round step 2
    def measure(self, inits: list) -> tuple[RRFModel, dict]:
        """The model and its per-leaf errors; with keep_better, warm-started leaves whose start
        has the smaller error are reverted to it first."""
        cfg, to_train = self.cfg, self.to_train
        model = self.assemble()
        t2 = time.perf_counter()
        ev = self.leaf_errors(model)
        warm = [j for j, l in enumerate(to_train) if cfg.warm_start and self.parent.get(l) is not None]
        if warm and cfg.keep_better:
            trial = list(self.params)
            for j in warm:
                trial[to_train[j]] = jax.tree_util.tree_map(np.asarray, inits[j])
            ev_ws = self.leaf_errors(self.assemble(trial))
            revert = [to_train[j] for j in warm if ev_ws["err"][to_train[j]] < ev["err"][to_train[j]]]
            if revert:
                for l in revert:
                    self.params[l] = trial[l]
                model = self.assemble()
                ev = self.leaf_errors(model)
            self.reverted += len(revert)
        self.timings["eval_s"] += time.perf_counter() - t2
        return model, ev

    def record(self, ev: dict, train_s: float, n_samples: int) -> dict:
        """Append and return this round's summary."""
        err, thr = ev["err"], self.cfg.error_threshold
        noisy = self.within_noise(ev)
        rec = {"round": self.round, "num_leaves": self.tree.num_leaves, "trained": len(self.to_train),
               "train_s": train_s, "reverted_total": self.reverted,
               "samples_per_s": n_samples / train_s if train_s > 0 else 0.0,
               "failing": int(((err > thr) & ~noisy).sum()), "within_noise": int(((err > thr) & noisy).sum()),
               "max_err": float(np.nanmax(err)), "val_rel_l2": ev["val_rel_l2"]}
        self.rounds.append(rec)
        return rec

    # ---- round step 3
    def choose_splits(self, ev: dict) -> list[int]:
        """Failing leaves (above the threshold and not within the noise) to split, worst first; a
        failing leaf at max_depth, beyond max_leaves or with a child holding fewer than min_samples
        training samples becomes final. The children's sample indices are cached for the next round."""
        cfg, tree = self.cfg, self.tree
        L = tree.num_leaves
        err = ev["err"]
        failing = ~self.meets_target(ev) & ~self.final
        depths = tree.leaf_depths()
        split_ids = []
        for l in np.argsort(-np.where(failing, err, -np.inf), kind="stable"):
            l = int(l)
            if not failing[l]:
                break
            if depths[l] >= cfg.max_depth or L + len(split_ids) >= cfg.max_leaves:
                self.final[l] = True
                self.limit[l] = "max_depth" if depths[l] >= cfg.max_depth else "max_leaves"
                continue
            (a_lo, a_hi), (b_lo, b_hi) = partition.child_boxes(tree, l)
            ia, ib = self.members(a_lo, a_hi), self.members(b_lo, b_hi)
            if len(ia) < self.min_samples or len(ib) < self.min_samples:
                self.final[l] = True
                self.limit[l] = "min_samples"
                continue
            split_ids.append(l)
            self.cached[l] = ia
            self.cached[L + len(split_ids) - 1] = ib
        return split_ids

    def split(self, split_ids: list[int]) -> None:
        """Split the leaves; both children of each start from the parent (trained next round)."""
        L = self.tree.num_leaves
        self.tree, origin = partition.split_leaves(self.tree, split_ids)
        parent = {l: (self.params[l], self.norms[l]) for l in split_ids}
        for j in range(L, self.tree.num_leaves):
            parent[j] = parent[int(origin[j])]
            self.params.append(self.params[int(origin[j])])
            self.norms.append(self.norms[int(origin[j])])
        self.parent = parent if self.cfg.warm_start else {k: None for k in parent}
        n_new = self.tree.num_leaves - L
        self.final = np.concatenate([self.final, np.zeros(n_new, bool)])
        self.limit = self.limit + [""] * n_new
        self.train_loss = np.concatenate([self.train_loss, np.full(n_new, np.nan)])
        self.to_train = list(split_ids) + list(range(L, self.tree.num_leaves))
        self.round += 1

    def stop_reasons(self, ev: dict) -> list[str]:
        """Why each leaf of the final tree stopped splitting: ``error_threshold`` (met it), ``noise``
        (within noise_factor of its noise floor), or the tree limit that stopped a leaf still above
        both: ``max_depth``, ``max_leaves``, ``min_samples`` (a child's expanded box held fewer
        training samples); ``unsplit`` for a failing leaf no limit stopped (not expected of a finished
        fit)."""
        met, noisy = ev["err"] <= self.cfg.error_threshold, self.within_noise(ev)
        return ["error_threshold" if met[l] else "noise" if noisy[l] else (self.limit[l] or "unsplit")
                for l in range(len(self.limit))]

    def report(self, model: RRFModel, ev: dict) -> dict:
        err = ev["err"]
        reasons = self.stop_reasons(ev)
        return {
            "hidden": list(self.hidden), "optimizer": self.cfg.optimizer, "num_leaves": model.num_leaves,
            "num_params": model.num_params, "model_bytes": model.model_bytes, "rounds": self.rounds,
            "passed": bool(np.all(self.meets_target(ev))), "val_rel_l2": ev["val_rel_l2"],
            "val_rel_mse": ev["val_rel_mse"], "train_rel_l2": ev["train_rel_l2"],
            "noise_factor": self.cfg.noise_factor, "leaves_within_noise": int(np.sum(self.within_noise(ev))),
            "leaves_stopped_by": {r: reasons.count(r) for r in STOP_REASONS if r in reasons or r != "unsplit"},
            "leaf": {"err": err, "noise_floor": ev["floor"], "within_noise": self.within_noise(ev),
                     "train_loss": self.train_loss, "depth": self.tree.leaf_depths(), "stopped_by": reasons,
                     **{f"val_{k}": v for k, v in ev["val"].items()},
                     **{f"train_{k}": v for k, v in ev["train"].items()}},
            **self.timings,
        }


# why a leaf of a finished fit stopped splitting (_AdaptiveFit.stop_reasons), in report order
STOP_REASONS = ("error_threshold", "noise", "max_depth", "max_leaves", "min_samples", "unsplit")


def _fit_size(X, Y, Xv, Yv, attributes, hidden, size_idx: int, cfg: FitConfig, init_model, on_round,
              progress: bool, Vv=None):
    """Adaptive fit of one network size: rounds of train, measure, split until nothing splits."""
    fit = _AdaptiveFit(X, Y, Xv, Yv, attributes, hidden, size_idx, cfg, init_model, Vv)
    bar = tqdm(total=cfg.max_leaves, desc=f"rrf {hidden}", disable=not progress) if tqdm else None
    while True:
        train_s, n_samples, inits = fit.train_new_leaves()
        model, ev = fit.measure(inits)
        rec = fit.record(ev, train_s, n_samples)
        if bar is not None:
            bar.n = min(rec["num_leaves"], cfg.max_leaves)
            bar.set_postfix(round=rec["round"], trained=rec["trained"], failing=rec["failing"],
                            max_err=f"{rec['max_err']:.3f}", val=f"{ev['val_rel_l2']:.3f}",
                            ksamp_s=f"{rec['samples_per_s'] / 1e3:.1f}")
            bar.refresh()
        if on_round is not None:
            on_round(model, {"round": rec["round"], "hidden": hidden, "rounds": list(fit.rounds)})
        split_ids = fit.choose_splits(ev)
        if not split_ids:
            break
        fit.split(split_ids)
    if bar is not None:
        bar.close()
    return model, fit.report(model, ev)


def _assemble(tree, params, norms, attributes, hidden, clip, overlap: float = 0.0) -> RRFModel:
    c, s, om, os = (np.stack([n[i] for n in norms]).astype(np.float32) for i in range(4))
    return RRFModel(tree, _stack(params), c, s, om, os, tuple(attributes), tuple(hidden), float(clip),
                    float(overlap))


def _leaf_errors(model, X, Y, Xv, Yv, min_val_samples, Vv=None):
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


def fit_rrf(X_train, Y_train, X_val, Y_val, attributes, config: FitConfig | None = None, *,
            init_model: RRFModel | None = None, on_round: Callable | None = None, progress: bool = True,
            return_report: bool = False, val_noise_var=None, **options):
    """Fit an RRF by adaptive kd-tree partitioning (see the module docstring and FitConfig).

    X_* (N, D) float32 raw features laid out by ``attributes``; Y_* (N, 3) indirect radiance;
    X_val / Y_val may be None. ``config`` (default FitConfig()) with ``options`` overriding its
    fields by name. Splits leaves whose error exceeds ``error_threshold`` (and, with
    ``noise_factor`` > 0, ``noise_factor`` times the leaf's noise floor) while depth < max_depth,
    leaves < max_leaves and both children hold >= min_samples training samples in their expanded
    boxes. ``val_noise_var`` (N_val, 3): an unbiased estimate of the variance of each validation
    target (e.g. ``rrf.scene.training_data.noise_variance`` of two independent traces). With
    several candidate sizes (``model.grow``), the first whose fit meets the target on every leaf
    (below the threshold or within the noise) is returned, else the one with the lowest validation rel_l2. ``init_model`` resumes at a round
    boundary (e.g. a model saved from ``on_round(model, info)``, called after every round) and
    continues as an uninterrupted run would. Returns RRFModel, or (RRFModel, report dict) with
    return_report.
    """
    cfg = FitConfig() if config is None else config
    if options:
        names = {f.name for f in dataclasses.fields(FitConfig)}
        unknown = sorted(set(options) - names)
        if unknown:
            raise ValueError(f"unknown fit option(s) {', '.join(unknown)}")
        cfg = dataclasses.replace(cfg, **options)
    attributes = features.as_attributes(attributes)
    X = np.ascontiguousarray(X_train, np.float32)
    Y = np.ascontiguousarray(Y_train, np.float32)
    D = features.total_width(attributes)
    if X.ndim != 2 or X.shape[1] != D or Y.shape != (X.shape[0], 3) or X.shape[0] == 0:
        raise ValueError(f"X_train must be (N, {D}) and Y_train (N, 3), got {X.shape}, {Y.shape}")
    Xv = None if X_val is None else np.ascontiguousarray(X_val, np.float32)
    Yv = None if Y_val is None else np.ascontiguousarray(Y_val, np.float32)
    if Xv is not None and (Xv.ndim != 2 or Xv.shape[1] != D or Yv.shape != (Xv.shape[0], 3)):
        raise ValueError(f"X_val must be (N, {D}) and Y_val (N, 3), got {Xv.shape}, {Yv.shape}")
    Vv = None
    if cfg.noise_factor > 0:
        if val_noise_var is None or Yv is None:
            raise ValueError("noise_factor > 0 needs validation data and val_noise_var (set noise_factor=0 to fit without)")
        Vv = np.ascontiguousarray(val_noise_var, np.float64)
        if Vv.shape != Yv.shape:
            raise ValueError(f"val_noise_var must be (N_val, 3) like Y_val {Yv.shape}, got {Vv.shape}")
        if np.any(Vv < 0):
            raise ValueError("val_noise_var has negative variances")
    for name, a in (("X_train", X), ("Y_train", Y), ("X_val", Xv), ("Y_val", Yv), ("val_noise_var", Vv)):
        if a is not None and not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains non-finite values")
    cands = sorted(cfg.candidates(), key=lambda h: mlp.num_params(D, h))
    start = 0
    if init_model is not None:
        if tuple(init_model.attributes) != attributes:
            raise ValueError("init_model attributes differ from the given attributes")
        if tuple(init_model.hidden) not in cands:
            raise ValueError(f"init_model hidden {init_model.hidden} not among {cands}")
        start = cands.index(tuple(init_model.hidden))
    best = None
    t0 = time.perf_counter()
    for i in range(start, len(cands)):
        model, rep = _fit_size(X, Y, Xv, Yv, attributes, cands[i], i, cfg, init_model if i == start else None,
                               on_round, progress, Vv)
        rep["size_index"] = i
        score = rep["val_rel_l2"] if np.isfinite(rep["val_rel_l2"]) else rep["train_rel_l2"]
        if best is None or score < best[2]:
            best = (model, rep, score)
        if rep["passed"]:
            best = (model, rep, score)
            break
    model, rep, _ = best
    rep["total_s"] = time.perf_counter() - t0
    rep["candidates"] = [list(h) for h in cands]
    return (model, rep) if return_report else model
