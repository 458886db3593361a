"""The whole fixed-point search at 1/2^k resolution (``reproject.kernel`` with ``coarse_only``).

Every enabled seed (plain, dual, latest), every iteration and the residual and depth tests run on the
flows and depths downsampled by f = 2^k (``reproject.coarse.downsample``: the nearest surface's flow
among the 2 x 2 texels at each block's centre); per coarse pixel the best seed is kept by the full
search's rule (``search.seed_choice``). The kernel then upsamples the winner's displacement p - q
(bilinear, ``coarse.upsample``) and makes ONE full-resolution lookup per direction there; pixels
whose full-resolution residual fails run the full search.

Units: coarse positions and displacements are coarse pixels (a full-resolution length / f); flow z
and depths are world units. Residuals are tested against eps1 in coarse pixels (f times as lenient
as at full resolution, which decides in the end). The latest seed's displacements, carried between
B-frames at full resolution, are read as the mean of each block's 2 x 2 centre texels, / f.
A coarse miss is trusted (the kernel skips the full search of a pixel whose one direction converged and
whose other failed at both levels) only where the block and its 8 neighbours all missed (``dilate``):
a block that straddles an edge takes its nearest surface's flow, so the farther surface's pixels beside
it may miss at the coarse level and still converge at full resolution.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from frames.fusion import materialize

from .coarse import coarse_shape, pad_edge
from .sample import pixel_centers, window, window_image, window_lerp, window_nearest_index
from .search import seed_choice


class CoarseSide(NamedTuple):
    """One I-frame's search inputs at the coarse level, flat (Nc, ...)."""

    flow: jnp.ndarray  # (Hc', Wc', 2) coarse px (window gathers; ``sample.window_image``)
    flat: jnp.ndarray  # (Nc, 2) the same, flat
    near: jnp.ndarray  # (Nc, 2) nearest surface's depth, its flow z
    other_flat: jnp.ndarray  # (Nc, 2) the other direction's coarse flow xy (dual seed)


class CoarseHit(NamedTuple):
    """The best seed's outcome per coarse pixel, flat (Nc, ...)."""

    disp: jnp.ndarray  # (Nc, 2) p - q, coarse px
    converged: jnp.ndarray  # (Nc,) on screen and residual < eps1 (coarse px)
    depth: jnp.ndarray  # (Nc,) extrapolated depth z + s V.z


def block_mean(img: jnp.ndarray, levels: int) -> jnp.ndarray:
    """(Hc, Wc, C): the mean of each block's 2 x 2 centre texels of img (H, W, C) (edge clamped, the
    taps of ``coarse.downsample``), no scaling."""
    f = 2 ** int(levels)
    h, w = img.shape[:2]
    hc, wc = coarse_shape(h, w, levels)
    v = pad_edge(img, ((0, hc * f - h), (0, wc * f - w), (0, 0)))
    taps = [v[i::f, j::f] for i in (f // 2 - 1, f // 2) for j in (f // 2 - 1, f // 2)]
    return 0.25 * (taps[0] + taps[1] + taps[2] + taps[3])


def to_pixels(values: jnp.ndarray, levels: int, height: int, width: int) -> jnp.ndarray:
    """(H * W, ...) the coarse value (Hc * Wc, ...) of each full-resolution pixel's block (no gather)."""
    f = 2 ** int(levels)
    hc, wc = coarse_shape(height, width, levels)
    rest = values.shape[1:]
    v = values.reshape((hc, 1, wc, 1) + rest)
    v = jnp.broadcast_to(v, (hc, f, wc, f) + rest).reshape((hc * f, wc * f) + rest)
    return v[:height, :width].reshape((height * width,) + rest)


def dilate(mask: jnp.ndarray) -> jnp.ndarray:
    """(Hc, Wc) bool: the texel or one of its 8 neighbours set (3 x 3 max, no gather)."""
    hc, wc = mask.shape
    m = jnp.pad(mask, 1)
    rows = m[:-2] | m[1:-1] | m[2:]
    return rows[:, :-2] | rows[:, 1:-1] | rows[:, 2:]


def sides(flow_f, near_f, flow_b, near_b) -> tuple[CoarseSide, CoarseSide]:
    """Both directions' coarse inputs from downsampled flows (Hc, Wc, 2) and (depth, flow z) (Hc, Wc, 2)."""
    hc, wc = flow_f.shape[:2]
    nc = hc * wc
    ff, fb = flow_f.reshape(nc, 2), flow_b.reshape(nc, 2)
    return (CoarseSide(window_image(flow_f), ff, near_f.reshape(nc, 2), fb),
            CoarseSide(window_image(flow_b), fb, near_b.reshape(nc, 2), ff))


def _one_seed(side: CoarseSide, hc: int, wc: int, p, s, q0, m: int):
    """(q, residual, depth, inside) of ``m`` bilinear iterations from q0, then the final lookup."""
    q = jax.lax.fori_loop(0, m, lambda _, q: p - s * window_lerp(side.flow, window(hc, wc, q)), q0)
    win = materialize(window(hc, wc, q), s)
    vq, near = materialize((window_lerp(side.flow, win), side.near[window_nearest_index(wc, win)]), s)
    d = q + s * vq - p
    inside = (q[..., 0] >= 0) & (q[..., 0] < wc) & (q[..., 1] >= 0) & (q[..., 1] < hc)
    e = jnp.where(inside, jnp.hypot(d[..., 0], d[..., 1]), jnp.inf)
    return materialize((q, e, near[..., 0] + s * near[..., 1], inside), s)  # one computation, however many consumers


def search(side: CoarseSide, hc: int, wc: int, s, kinds: tuple, iterations: int, latest_disp, latest_scale,
           eps1, eps2) -> CoarseHit:
    """Every seed of ``kinds`` with ``iterations`` iterations on the coarse level, the best kept per pixel.
    ``latest_disp`` (Nc, 2) coarse px: the previous B-frame's p - q (``block_mean`` / f), scaled by
    ``latest_scale``. The plain seed's first iteration reads the texel at the pixel centre itself."""
    p = pixel_centers(hc, wc, side.flat.dtype).reshape(hc * wc, 2)
    outs = []
    for kind in kinds:
        if kind == "plain" and iterations >= 1:
            outs.append(_one_seed(side, hc, wc, p, s, p - s * side.flat, iterations - 1))
            continue
        q0 = {"plain": p, "dual": p + s * side.other_flat, "latest": p - latest_scale * latest_disp}[kind]
        outs.append(_one_seed(side, hc, wc, p, s, q0, iterations))
    q, e, z, ins = outs[-1]
    if len(outs) > 1:  # the pick as a chain of selects (kernel._best's reason)
        k = seed_choice(jnp.stack([o[1] for o in outs]), jnp.stack([o[2] for o in outs]),
                        jnp.stack([o[3] for o in outs]), eps1, eps2)
        for i in range(len(outs) - 2, -1, -1):
            m = k == i
            q, e, z, ins = (jnp.where(m[:, None], outs[i][0], q), jnp.where(m, outs[i][1], e),
                            jnp.where(m, outs[i][2], z), jnp.where(m, outs[i][3], ins))
    return materialize(CoarseHit(p - q, ins & (e < eps1), z), s)
