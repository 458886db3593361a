"""The coarse-to-fine start (reproject.coarse, ``coarse_levels``): the downsampling against a numpy reference,
the upsampling against sample.bilinear, convergence to the full search's fixed point on smooth flows,
coarse_levels=0 bit-identical to the plain kernel, finite output at +inf depth, the parameters' checks."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from reproject import coarse, kernel
from reproject.interpolate import check_pair
from reproject.params import SearchParams
from reproject.sample import bilinear, pixel_centers
from reproject.search import search_frame
from reproject.synthetic import LayeredScene, demo_scene


def _numpy_downsample(flow, depth, f, eps2):
    """Block by block, with Python loops: the 2 x 2 texels around the block centre (indices clamped to the
    frame), their nearest depth, the mean flow of those on that surface, / f."""
    h, w = depth.shape
    hc, wc = -(-h // f), -(-w // f)
    vc, zc = np.zeros((hc, wc, 2)), np.zeros((hc, wc))
    for i in range(hc):
        for j in range(wc):
            taps = [(min(f * i + a, h - 1), min(f * j + b, w - 1)) for a in (f // 2 - 1, f // 2) for b in (f // 2 - 1, f // 2)]
            z = np.array([depth[t] for t in taps])
            v = np.array([flow[t] for t in taps])
            zmin = z.min()
            sel = z <= zmin + eps2 * abs(zmin) if np.isfinite(zmin) else np.ones(z.shape, bool)
            vc[i, j], zc[i, j] = v[sel].mean(0) / f, zmin
    return vc, zc


@pytest.mark.parametrize("levels,h,w", [(1, 4, 6), (1, 5, 7), (2, 7, 9), (3, 5, 3)])
def test_downsample_matches_numpy_reference(levels, h, w):
    rng = np.random.default_rng(levels * 100 + h)
    flow = rng.normal(0.0, 3.0, (h, w, 2)).astype(np.float32)
    depth = rng.choice([2.0, 2.05, 3.0, np.inf], (h, w)).astype(np.float32)
    depth[0, :] = np.inf  # whole background blocks where the first row dominates
    vc, zc = coarse.downsample(jnp.asarray(flow), jnp.asarray(depth), levels, 0.05)
    rv, rz = _numpy_downsample(flow.astype(np.float64), depth.astype(np.float64), 2 ** levels, 0.05)
    assert vc.shape == rv.shape and zc.shape == rz.shape == coarse.coarse_shape(h, w, levels)
    np.testing.assert_allclose(np.asarray(vc), rv, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(np.asarray(zc), rz.astype(np.float32))


def test_downsample_foreground_wins_at_an_edge():
    """A 2 x 2 block with one near texel moving (4, 0) and three far ones at rest moves with the near one."""
    flow = np.zeros((2, 2, 2), np.float32)
    flow[0, 0] = (4.0, 0.0)
    depth = np.array([[1.0, 9.0], [9.0, np.inf]], np.float32)
    vc, zc = coarse.downsample(jnp.asarray(flow), jnp.asarray(depth), 1, 0.05)
    np.testing.assert_allclose(np.asarray(vc)[0, 0], (2.0, 0.0))
    assert float(zc[0, 0]) == 1.0


@pytest.mark.parametrize("levels,h,w", [(1, 6, 8), (2, 9, 13), (3, 8, 5)])
def test_upsample_is_bilinear_at_scaled_pixel_centres(levels, h, w):
    f = 2 ** levels
    hc, wc = coarse.coarse_shape(h, w, levels)
    d = np.random.default_rng(levels).normal(size=(hc, wc, 2)).astype(np.float32)
    got = coarse.upsample(jnp.asarray(d), levels, h, w)
    ref = bilinear(jnp.asarray(d), pixel_centers(h, w) / f)
    np.testing.assert_allclose(np.asarray(got), np.asarray(ref), rtol=1e-5, atol=1e-6)


def _smooth_scene(h=64, w=96):
    """demo_scene's zooming, rotating, panning background alone: smooth flows everywhere."""
    return dataclasses.replace(demo_scene(h, w), fg_box=None)


@pytest.mark.parametrize("levels", [1, 2, 3])
@pytest.mark.parametrize("alpha", [0.25, 0.5, 0.75])
def test_coarse_start_converges_to_the_full_search(levels, alpha):
    """On smooth flows the coarse start plus one or two finishing iterations lands on the full search's q
    (10 plain-seeded iterations): within 0.02 px with 2 finishing iterations, 0.1 px with 1 (stated
    tolerances; the iteration contracts by s |dV/dx| ~ 0.05 per step here), off the 2-pixel border band."""
    prev, nxt = _smooth_scene().frames()
    rgb0, z0, vf, _, _, _ = check_pair(prev, nxt)
    h, w = z0.shape
    ref = search_frame(jnp.asarray(vf), jnp.asarray(z0), alpha, iterations=10).pos
    p = pixel_centers(h, w)
    disp = coarse.start_displacement(jnp.asarray(vf[..., :2]), jnp.asarray(z0), alpha, levels, 3, 0.05)
    q = p - disp.reshape(h, w, 2)
    for m, tol in ((1, 0.1), (2, 0.02)):
        qm = q
        for _ in range(m):
            qm = p - alpha * bilinear(jnp.asarray(vf[..., :2]), qm)
        err = np.abs(np.asarray(qm - ref))[2:-2, 2:-2]
        assert err.max() < tol, (m, err.max())


def _run(prev, nxt, n, params):
    alphas = [k / n for k in range(1, n)]
    sf, sb = kernel.latest_scales(alphas)
    arrs = [jnp.asarray(x) for x in check_pair(prev, nxt)]
    return jax.device_get(kernel.interval_fn(*arrs, np.asarray(alphas, np.float32), sf, sb, params))


@pytest.mark.parametrize("levels,finish", [(1, 1), (2, 2), (3, 1)])
def test_coarse_kernel_matches_full_kernel_on_smooth_flows(levels, finish):
    """The whole B-frame: same colours as the default kernel within 2e-3 (off the border band), no failures."""
    prev, nxt = _smooth_scene().frames()
    ref = _run(prev, nxt, 4, SearchParams())
    got = _run(prev, nxt, 4, SearchParams(coarse_levels=levels, coarse_finish_iterations=finish))
    assert not got.fail[:, 2:-2, 2:-2].any()
    np.testing.assert_allclose(got.rgb[:, 2:-2, 2:-2], ref.rgb[:, 2:-2, 2:-2], atol=2e-3)


def test_coarse_levels_zero_is_bit_identical():
    """coarse_levels=0 (with any coarse_finish_iterations) is the default kernel, bit for bit."""
    prev, nxt = LayeredScene(height=24, width=32, fg_box=(8.0, 6.0, 18.0, 18.0), fg_velocity=(9.0, 2.0),
                             light_change=0.3).frames()
    a = _run(prev, nxt, 4, SearchParams())
    b = _run(prev, nxt, 4, SearchParams(coarse_levels=0, coarse_finish_iterations=3))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


def test_infinite_depth_stays_finite():
    """Background at +inf depth and a moving foreground box: finite colours, no NaN in the coarse start."""
    scene = LayeredScene(height=20, width=30, bg_shift=(3.0, -1.0), bg_depth=np.inf, fg_box=(6.0, 5.0, 15.0, 14.0),
                         fg_velocity=(5.0, 2.0), light_change=0.2)
    prev, nxt = scene.frames()
    _, z0, vf, _, _, _ = check_pair(prev, nxt)
    for levels in (1, 2, 3):
        disp = coarse.start_displacement(jnp.asarray(vf[..., :2]), jnp.asarray(z0), 0.5, levels, 3, 0.05)
        assert np.isfinite(np.asarray(disp)).all()
        out = _run(prev, nxt, 4, SearchParams(coarse_levels=levels))
        assert np.isfinite(out.rgb).all()


@pytest.mark.parametrize("kw", [dict(coarse_levels=-1), dict(coarse_levels=1.0), dict(coarse_levels=True),
                                dict(coarse_finish_iterations=-1), dict(coarse_levels=11),
                                dict(coarse_levels=1, latest_first=True),
                                dict(coarse_levels=1, extra_seeds="everywhere")])
def test_bad_coarse_settings_refuse(kw):
    with pytest.raises(ValueError):
        SearchParams(**kw)
