"""Grouped prediction: the samples of each leaf in tiles, one batched matmul per layer.

The host plans the tiles (:func:`grouping_plan` for a batch, :func:`static_plan` for a real-time
frame, whose shapes do not depend on its content) and the bucket indices
(:func:`grouping_indices`); the jitted kernel gathers X into per-leaf tiles, runs every tile
through its leaf's network and gathers the outputs back. :func:`predict_lights` sums several
lights by linearity (the networks are trained for one white unit-intensity point light).
"""
from __future__ import annotations

import functools
import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from rrf.model import features, mlp, normalize, partition, train
from rrf.model.ensemble.model import LeafNets, RRFModel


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
    ``tile_start[l] * tile + k``: one shift per leaf, no division.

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
    weights. Samples on the minor axis: XLA's CPU matmuls of (H, D) x (D, K) with small D, H are
    faster than (K, D) x (D, H)."""
    h = x_n
    stack = mlp.layers(params)  # the stacked kernels and biases, read directly
    for i, (W, b) in enumerate(stack):
        h = jnp.einsum("tdh,tdk->thk", W[tile_leaf], h, precision=precision) + b[tile_leaf][:, :, None]
        if i < len(stack) - 1:
            h = jnp.tanh(h)
    return h


CHUNK_SAMPLES = 16384  # samples per step of the grouped kernel: its activations stay in cache


class Tiles(NamedTuple):
    """A grouping on the device side of the kernels: ``src`` (n_tiles * tile,) the row of X in each
    slot (X's row count for an empty slot), ``tile_leaf`` (n_tiles,) each tile's leaf, ``n_used``
    (int32 scalar) the tiles in use, which come first."""

    src: jax.Array
    tile_leaf: jax.Array
    n_used: jax.Array


@partial(jax.jit, static_argnames=("clip", "light_col", "chunk"))
def _grouped_kernel(nets: LeafNets, tiles: Tiles, dst, X, lights, colors, clip, light_col, chunk):
    """Per-sample outputs (N, 3) of :func:`tile_outputs`: each sample's slot gathered back (dst)."""
    return tile_outputs(nets, tiles, X, lights, colors, clip, light_col, chunk)[dst]


def tile_outputs(nets: LeafNets, tiles: Tiles, X, lights, colors, clip, light_col, chunk):
    """Gather X into (n_tiles, D, tile) buckets (``tiles.src``), batched per-tile MLP; the slot
    outputs (n_tiles * tile, 3) (empty and skipped slots 0). Traced inside the jitted kernels.
    light_col < 0: X is complete. Otherwise X lacks the light columns, which are inserted at
    column ``light_col`` for each light k and the outputs summed with weights colors[k]; when the
    networks take 7 columns more than X (``to_light`` follows the light), the 4 derived columns are
    computed there from the positions and light k (:func:`features.to_light`).

    The tiles go through the network ``chunk`` tiles at a time (lax.map, ~CHUNK_SAMPLES
    samples), so each layer's activations stay in cache instead of streaming the whole frame's
    (20, N) arrays through memory once per layer and activation. Steps at or beyond ``n_used``
    (traced) are skipped by ``lax.cond``: their outputs are zeros, so padded plans cost no
    evaluations. Shapes depend only on (N, D, n_tiles, tile, K): a frame's content (hit pixels,
    leaves hit) never recompiles it."""
    params, c, s, m, os = nets
    src, tile_leaf, n_used = tiles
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


def light_arrays(lights, colors):
    """The kernels' (K, 3) light positions and colours; K = 0 without lights (X complete)."""
    if lights is None:
        return jnp.zeros((0, 3), jnp.float32), jnp.zeros((0, 3), jnp.float32)
    return lights, colors


def predict_leaves(model: RRFModel, X, leaf, tile: int | None = None, lights=None, colors=None,
                   light_col: int = -1) -> jax.Array:
    """Grouped prediction (N, 3) of samples X whose leaves ``leaf`` (N,) are known, planned for
    their content (:func:`grouping_plan`); lights as in :func:`tile_outputs`."""
    leaf = np.asarray(leaf)
    L = model.num_leaves
    tile, n_tiles = grouping_plan(np.bincount(leaf, minlength=L), tile)
    src, dst, tile_leaf = grouping_indices(leaf, L, tile, n_tiles)
    lights, colors = light_arrays(lights, colors)
    chunk = math.gcd(n_tiles, max(1, CHUNK_SAMPLES // tile))
    return _grouped_kernel(model.nets, Tiles(src, tile_leaf, np.int32(n_tiles)), dst, X, lights, colors,
                           clip=model.clip, light_col=light_col, chunk=chunk)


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
    lights, colors = light_arrays(lights, colors)
    return _grouped_kernel(model.nets, Tiles(src, tile_leaf, np.int32(n_used)), dst, X, lights, colors,
                           clip=model.clip, light_col=light_col, chunk=plan.chunk)


def predict_grouped(model: RRFModel, X, tile: int | None = None) -> jax.Array:
    """Prediction (N, 3) by grouping samples into per-leaf tiles and batched matmuls.

    Leaf lookup (jitted); the leaf ids come to the host, which plans the tiles and the bucket
    indices (numpy radix sort); the jitted kernel gathers X into
    (n_tiles, tile, D) buckets, runs one einsum per layer with per-tile weights, gathers back.
    """
    X = jnp.asarray(X, jnp.float32)
    if X.shape[0] == 0:
        return jnp.zeros((0, 3), jnp.float32)
    leaf = partition.lookup(model.tree, X[:, :3])
    return predict_leaves(model, X, leaf, tile)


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
    return predict_leaves(model, X, leaf, tile, lights, colors, light_col=col)
