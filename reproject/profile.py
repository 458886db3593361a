"""Where a B-frame's time goes, and how far it is from the memory limit (pure JAX and numpy; the
reprojection benchmark reports these, bench.reproject.timing.run_timing).

- ``bframe_bytes(h, w)``: the bytes a B-frame must touch at the least: read both I-frames' colour,
  depth and flow once (2 x 7 float32 per pixel) and write the output colour (3 float32) and fail
  mask (1 byte).
- ``copy_bandwidth(nbytes, repeats)``: GB/s (bytes read + written per second) of a jitted ``x + 0``
  and of numpy's ``copyto`` on a float32 array of ``nbytes``, measured now (the machine's load
  included); floor = bytes / bandwidth.
- ``stage_times(arrs, alpha, params, repeats)``: the kernel's stages (packing, first-seed searches (with
  ``coarse_only``: the coarse level and the full-resolution lookups), shading of every pixel, extra seeds
  (the full search) with the re-shading of their pixels, transfer to the host) as separately jitted calls on one frame, interleaved
  rounds; wall and process CPU ms. Separate calls materialise every stage's outputs, so their sum
  exceeds the fused kernel's time a little.
- ``kernel_rounds(arrs, n, params, repeats)``: per-B-frame ms of the dense one-frame kernel
  (reproject.dense, one call per frame) and of the interval kernel (one call for all n - 1 frames),
  interleaved rounds, each up to its results on the host.
"""
from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from . import dense, kernel
from .params import SearchParams


def bframe_bytes(h: int, w: int) -> int:
    n = int(h) * int(w)
    return 2 * 7 * 4 * n + 3 * 4 * n + n


def _rounds(tasks: dict, repeats: int) -> dict:
    """Warm-up, then ``repeats`` rounds of every task in rotated order; {name: {"wall": [ms], "cpu": [ms]}}."""
    names = list(tasks)
    for f in tasks.values():
        f()
    out = {k: {"wall": [], "cpu": []} for k in names}
    for r in range(max(1, int(repeats))):
        order = names[r % len(names):] + names[:r % len(names)]
        for k in order:
            c0, t0 = time.process_time(), time.perf_counter()
            tasks[k]()
            out[k]["wall"].append(1e3 * (time.perf_counter() - t0))
            out[k]["cpu"].append(1e3 * (time.process_time() - c0))
    return out


def copy_bandwidth(nbytes: int = 64 << 20, repeats: int = 7) -> dict:
    """{"jax_x_plus_0", "numpy_copyto"}: {"wall": [ms], "cpu": [ms], "gb_s": median GB/s (2 x nbytes / time)}."""
    n = max(1, int(nbytes) // 4)
    x = jnp.asarray(np.random.default_rng(0).random(n, np.float32))
    add = jax.jit(lambda a: a + 0)
    src = np.asarray(x)
    dst = np.empty_like(src)
    res = _rounds({"jax_x_plus_0": lambda: jax.block_until_ready(add(x)),
                   "numpy_copyto": lambda: np.copyto(dst, src)}, repeats)
    for v in res.values():
        v["gb_s"] = 2 * 4 * n / (1e-3 * float(np.median(v["wall"]))) / 1e9
        v["bytes"] = 2 * 4 * n
    return res


def stage_times(arrs, alpha: float, params: SearchParams, repeats: int = 5) -> dict:
    """Per-stage wall / CPU ms lists of one B-frame at ``alpha`` (latest seed scaled by 0: first frame)."""
    z0 = arrs[1]
    h, w = z0.shape
    dev = [jnp.asarray(x) for x in arrs]
    a = jnp.float32(alpha)
    zero = jnp.float32(0)
    disp = jnp.zeros((h * w, 2), jnp.float32)
    pack = kernel.pack_fn
    buf = pack(*dev)
    plan = kernel.seed_plan(params, chained=False)
    lat = lambda d: kernel.Latest(d, d, zero, zero)
    if params.coarse_only:  # the coarse level and the full-resolution lookups, and the pixels of the full search
        first = jax.jit(lambda b, a, d: kernel.coarse_only_pass(b, h, w, a, lat(d), params, plan))
        fwd, bwd, need = first(buf, a, disp)
    else:
        first = jax.jit(lambda b, a, d: kernel.first_pass(b, h, w, a, lat(d), params, plan))
        (fwd, bwd), need = first(buf, a, disp), None
    shade = jax.jit(lambda b, a, f, g: kernel.shade_rows(b, h, w, a, f, g, params))
    sh = shade(buf, a, fwd, bwd)
    merged = kernel.Merged(sh.rgb, sh.fail, sh.source, fwd.pos, bwd.pos)
    extra = jax.jit(lambda b, a, d, f, g, m, nd: kernel.extra_pass(b, h, w, a, lat(d), f, g, m, params, plan, nd))
    out, _ = extra(buf, a, disp, fwd, bwd, merged, need)
    return _rounds({
        "pack": lambda: jax.block_until_ready(pack(*dev)),
        "first_seed_search": lambda: jax.block_until_ready(first(buf, a, disp)),
        "shading": lambda: jax.block_until_ready(shade(buf, a, fwd, bwd)),
        "extra_seeds": lambda: jax.block_until_ready(extra(buf, a, disp, fwd, bwd, merged, need)),
        "transfer": lambda: jax.device_get((out.rgb, out.fail, out.source)),
    }, repeats)


def kernel_rounds(arrs, n: int, params: SearchParams, repeats: int = 5) -> dict:
    """{"dense": .., "interval": ..}: wall / CPU ms per B-frame (all n - 1 frames' time / (n - 1))."""
    dev = [jnp.asarray(x) for x in arrs]
    alphas = [k / n for k in range(1, n)]
    sf, sb = kernel.latest_scales(alphas)
    al = np.asarray(alphas, np.float32)

    def run_dense():
        outs = dense.frames(*dev, alphas, params)
        return [jax.device_get((o.rgb, o.fail, o.source)) for o in outs]

    res = _rounds({"dense": run_dense,
                   "interval": lambda: jax.device_get(kernel.interval_fn(*dev, al, sf, sb, params))}, repeats)
    for v in res.values():
        v["wall"] = [t / (n - 1) for t in v["wall"]]
        v["cpu"] = [t / (n - 1) for t in v["cpu"]]
    return res
