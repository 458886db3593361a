"""The interval kernel (reproject.kernel) against the dense one-frame kernel (reproject.dense) and a plain
composition of the dense rules: every seed combination and n, the compacted extra-seed pass, cheaper
lookups bounded against the exact path, and no recompilation across frame pairs of one size."""
import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from frames.exr import FrameBuffers
from frames.metrics import psnr
from reproject import blend, dense, kernel
from reproject.init import build_seeds
from reproject.interpolate import check_pair, interpolate
from reproject.params import SearchParams
from reproject.sample import pixel_centers
from reproject.search import search
from reproject.synthetic import LayeredScene, demo_scene

H, W = 24, 32
FLAGS = [dict(zip(("plain", "dual", "latest"), b)) for b in itertools.product((True, False), repeat=3) if any(b)]


def _cases():
    return {"demo": demo_scene(H, W).frames(),
            "layered": LayeredScene(height=H, width=W, fg_box=(8.0, 6.0, 18.0, 18.0), fg_velocity=(9.0, 2.0),
                                    light_change=0.3).frames()}


def _kernel(prev, nxt, n, params):
    alphas = [k / n for k in range(1, n)]
    sf, sb = kernel.latest_scales(alphas)
    arrs = [jnp.asarray(x) for x in check_pair(prev, nxt)]
    return jax.device_get(kernel.interval_fn(*arrs, np.asarray(alphas, np.float32), sf, sb, params)), arrs, alphas


def _assert_same_frames(got_rgb, got_fail, got_src, ref_rgb, ref_fail, ref_src, what):
    """Equal fail masks; colours equal (1e-5) wherever the source codes agree. Codes may differ only by a
    tie of the two directions' residuals (both ~1e-6 px: rounding decides which blend pair is used),
    i.e. between BLEND_FORWARD and BLEND_BACKWARD (measured: up to 3.5 % of the pixels at alpha = 1/2, where
    exact flows give equal residuals), where colours agree to 2e-3."""
    assert np.array_equal(got_fail, ref_fail), what
    same = got_src == ref_src
    blends = (blend.BLEND_FORWARD, blend.BLEND_BACKWARD)
    assert np.isin(got_src[~same], blends).all() and np.isin(ref_src[~same], blends).all(), what
    assert (~same).mean() < 0.1, what
    np.testing.assert_allclose(got_rgb[same], ref_rgb[same], atol=1e-5, err_msg=what)
    np.testing.assert_allclose(got_rgb[~same], ref_rgb[~same], atol=2e-3, err_msg=what)


@pytest.mark.parametrize("case", ["demo", "layered"])
def test_every_seed_combination_equals_the_dense_kernel(case):
    prev, nxt = _cases()[case]
    for flags in FLAGS:
        params = SearchParams(**flags, extra_seeds="everywhere")
        out, arrs, alphas = _kernel(prev, nxt, 3, params)
        ref = jax.device_get(dense.frames(*arrs, alphas, params))
        for k, r in enumerate(ref):
            _assert_same_frames(out.rgb[k], out.fail[k], out.source[k], r.rgb, r.fail, r.source, f"{case} {flags} k={k + 1}")


@pytest.mark.parametrize("n", [2, 4])
def test_default_kernel_equals_dense_kernel_for_n(n):
    prev, nxt = _cases()["demo"]
    params = SearchParams(extra_seeds="everywhere")
    out, arrs, alphas = _kernel(prev, nxt, n, params)
    for k, r in enumerate(jax.device_get(dense.frames(*arrs, alphas, params))):
        _assert_same_frames(out.rgb[k], out.fail[k], out.source[k], r.rgb, r.fail, r.source, f"n={n} k={k + 1}")


@pytest.mark.parametrize("mode", ["reject", "mix"])
@pytest.mark.parametrize("case", ["demo", "layered"])
def test_silhouette_modes_equal_the_dense_kernel(case, mode):
    prev, nxt = _cases()[case]
    params = SearchParams(extra_seeds="everywhere", silhouettes=mode)
    out, arrs, alphas = _kernel(prev, nxt, 4, params)
    code = blend.SILHOUETTE if mode == "reject" else blend.SILHOUETTE_MIXED
    flagged = 0
    for k, r in enumerate(jax.device_get(dense.frames(*arrs, alphas, params))):
        _assert_same_frames(out.rgb[k], out.fail[k], out.source[k], r.rgb, r.fail, r.source, f"{case} {mode} k={k + 1}")
        flagged += int((out.source[k] == code).sum())
    assert flagged > 0  # the rule acts on these cases


def _where_needed_reference(arrs, alphas, params):
    """The where_needed rule composed from the dense pieces: per direction the first enabled seed's search
    and the all-seeds search, both at every pixel; the all-seeds one kept where the first seed's two
    searches did not both converge on one surface; then blend.shade."""
    rgb0, z0, vf, rgb1, z1, vb = arrs
    h, w = z0.shape
    p = pixel_centers(h, w)
    kinds = [k for k in ("plain", "dual", "latest") if getattr(params, k)]
    only_first = {k: k == kinds[0] for k in ("plain", "dual", "latest")}
    flags = tuple(getattr(params, k) for k in ("plain", "dual", "latest"))
    disp_f = disp_b = jnp.zeros((h, w, 2))
    sfs, sbs = kernel.latest_scales(alphas)
    out = []
    for a, sf, sb in zip(alphas, sfs, sbs):
        a = jnp.float32(a)
        res = {}
        for name, fl in (("first", tuple(only_first[k] for k in ("plain", "dual", "latest"))), ("all", flags)):
            seeds_f = build_seeds(p, vb, a, disp_f, sf, *fl)
            seeds_b = build_seeds(p, vf, 1.0 - a, disp_b, sb, *fl)
            res[name] = (search(vf, z0, a, seeds_f, params.iterations, params.eps1, params.eps2),
                         search(vb, z1, 1.0 - a, seeds_b, params.iterations, params.eps1, params.eps2))
        (f1, b1), (fa, ba) = res["first"], res["all"]
        need = ~(blend.converged(f1, params.eps1) & blend.converged(b1, params.eps1)
                 & blend.depth_agree(f1.depth, b1.depth, params.eps2))
        pick = lambda x, y: type(x)(*(jnp.where(need.reshape(need.shape + (1,) * (u.ndim - 2)), v, u) for u, v in zip(x, y)))
        fwd, bwd = pick(f1, fa), pick(b1, ba)
        sh = blend.shade(blend.IFrameSide(rgb0, None, vf, fwd), blend.IFrameSide(rgb1, None, vb, bwd), a, params)
        out.append((np.asarray(sh.rgb), np.asarray(sh.fail), np.asarray(sh.source), int(need.sum())))
        disp_f, disp_b = p - fwd.pos, p - bwd.pos
    return out


@pytest.mark.parametrize("flags", [{}, dict(plain=False), dict(latest=False)], ids=["all", "dual+latest", "plain+dual"])
def test_compacted_extra_seeds_equal_the_dense_rule(flags):
    prev, nxt = _cases()["layered"]
    params = SearchParams(**flags)
    out, arrs, alphas = _kernel(prev, nxt, 4, params)
    for k, (rgb, fail, src, count) in enumerate(_where_needed_reference(arrs, alphas, params)):
        assert int(out.extra_count[k]) == count > 0
        _assert_same_frames(out.rgb[k], out.fail[k], out.source[k], rgb, fail, src, f"{flags} k={k + 1}")


def test_extra_seed_chunks_cover_every_count():
    n = H * W
    assert kernel.extra_chunk(n) == n  # a small frame is one trip
    assert kernel.extra_chunk(512 * 512) == 4096 and kernel.extra_chunk(1024 * 1024) == 16384
    assert kernel.extra_chunk(700 * 300) % 64 == 0
    # Zero flow: nothing needs the extra seeds (no trip); flows off screen: every pixel (the whole frame).
    rgb = np.random.default_rng(0).random((H, W, 3)).astype(np.float32)
    z = np.full((H, W), 3.0, np.float32)
    zero = np.zeros((H, W, 3), np.float32)
    off = zero.copy()
    off[..., 0] = 1e4
    for vf, expect in ((zero, 0), (off, n)):
        out, arrs, alphas = _kernel(FrameBuffers(rgb, z, vf, None), FrameBuffers(rgb, z, None, -vf), 3, SearchParams())
        assert out.extra_count.tolist() == [expect, expect]
        ref = jax.device_get(dense.frames(*arrs, alphas, SearchParams()))
        for k, r in enumerate(ref):
            _assert_same_frames(out.rgb[k], out.fail[k], out.source[k], r.rgb, r.fail, r.source, f"count {expect}")


def test_extra_seed_trips_equal_one_trip(monkeypatch):
    """Several trips of the extra-seed loop (the chunk forced small, a partial last trip) give the frames
    of one trip over every needed pixel, bit for bit."""
    prev, nxt = _cases()["layered"]
    one, _, _ = _kernel(prev, nxt, 4, SearchParams())
    counts = one.extra_count.tolist()
    monkeypatch.setattr(kernel, "extra_chunk", lambda n: 64)
    kernel.interval_fn.clear_cache()
    try:
        many, _, _ = _kernel(prev, nxt, 4, SearchParams())
    finally:
        kernel.interval_fn.clear_cache()
    assert all(c > 64 and c % 64 for c in counts), counts
    for a, b in zip(one, many):
        np.testing.assert_array_equal(a, b)


def test_where_needed_matches_all_seeds_on_the_demo_ground_truth():
    # The weakness of running the extra seeds only where needed: where both first-seed searches converged
    # on one surface, a lower-residual extra seed no longer replaces them. Measured on the demo scene: at
    # 48x64, alpha = 1/2, 34.49 dB against 34.89 dB with every seed everywhere; at 256x256 equal to 0.001 dB.
    scene = demo_scene(48, 64)
    prev, nxt = scene.frames()
    gts = scene.ground_truth(4)
    every = interpolate(prev, nxt, 4, SearchParams(extra_seeds="everywhere"))
    needed = interpolate(prev, nxt, 4, SearchParams())
    for e, m, gt in zip(every, needed, gts):
        assert psnr(m.rgb, gt) > psnr(e.rgb, gt) - 0.5
        assert m.fail_fraction <= e.fail_fraction + 1e-9 and 0 < m.extra_fraction < 0.5


@pytest.mark.parametrize("nearest, max_db", [(1, 0.3), (2, 0.6)])
def test_nearest_iterations_bounded_against_the_exact_path(nearest, max_db):
    # Nearest flow lookups before the last (bilinear) iteration: on the demo scene (zoom, rotation, pan and
    # a moving box; exact ground truth) PSNR stays within max_db of the exact path (measured at 48x64: 0.17 dB
    # lower with one nearest iteration, 0.46 dB with two; off by default, it bought no measured speed) and the fail mask
    # changes on under 0.5 % of the pixels; the colour changes on under 2 % of them by more than 1e-3.
    scene = demo_scene(48, 64)
    prev, nxt = scene.frames()
    gts = scene.ground_truth(4)
    exact = interpolate(prev, nxt, 4, SearchParams())
    cheap = interpolate(prev, nxt, 4, SearchParams(nearest_iterations=nearest))
    for e, c, gt in zip(exact, cheap, gts):
        assert abs(psnr(c.rgb, gt) - psnr(e.rgb, gt)) < max_db
        assert (c.fail != e.fail).mean() < 0.005
        assert (np.abs(c.rgb - e.rgb).max(-1) > 1e-3).mean() < 0.02


def test_no_recompilation_across_frame_pairs_of_one_size():
    # Different content, motion and fail counts (none, some, all pixels; no, one and every extra-seed trip), one size:
    # the packing program is traced once and the B-frame program twice (an interval's first frame, without a
    # latest seed, and the frames after it). A new n (more frames per interval, other alphas and latest-seed
    # scales) traces neither again: they are arguments of the per-frame programs.
    rng = np.random.default_rng(1)
    rgb = lambda: rng.random((H, W, 3)).astype(np.float32)
    z = np.full((H, W), 3.0, np.float32)
    zero = np.zeros((H, W, 3), np.float32)
    off = zero.copy()
    off[..., 0] = 1e4
    pairs = [demo_scene(H, W).frames(), _cases()["layered"],
             (FrameBuffers(rgb(), z, zero, None), FrameBuffers(rgb(), z, None, zero)),
             (FrameBuffers(rgb(), z, off, None), FrameBuffers(rgb(), z, None, -off))]
    params = SearchParams(fill="farther", nearest_iterations=1)  # static fields no other test compiles at this size
    before = dict(kernel.TRACES)
    traced = lambda: {k: kernel.TRACES[k] - before.get(k, 0) for k in ("interval", "pack")}
    fails = set()
    for prev, nxt in pairs * 2:
        fails |= {round(f.fail_fraction, 4) for f in interpolate(prev, nxt, 3, params, warmup=False)}
    assert traced()["interval"] == 2 and traced()["pack"] <= 1
    assert len(fails) >= 3  # the pairs did differ in their fail counts
    interpolate(*pairs[0], 5, params, warmup=False)
    interpolate(*pairs[1], 2, params, warmup=False)
    assert traced()["interval"] == 2 and traced()["pack"] <= 1
