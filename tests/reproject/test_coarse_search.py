"""The coarse-only search (reproject.coarse_search, ``coarse_only``): the coarse level's loop against a
Python loop of sample.bilinear, the whole B-frame against the full search on exact synthetic flows, the
quality against ground truth with an occluder, no recompiles across frames, the settings' checks."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from reproject import coarse, coarse_search, kernel
from reproject.interpolate import check_pair
from reproject.params import SearchParams
from reproject.sample import bilinear, pixel_centers
from reproject.search import search_frame
from reproject.synthetic import LayeredScene, demo_scene


def _run(prev, nxt, n, params):
    alphas = [k / n for k in range(1, n)]
    sf, sb = kernel.latest_scales(alphas)
    arrs = [jnp.asarray(x) for x in check_pair(prev, nxt)]
    return jax.device_get(kernel.interval_fn(*arrs, np.asarray(alphas, np.float32), sf, sb, params))


def _smooth_scene(h=64, w=96):
    return dataclasses.replace(demo_scene(h, w), fg_box=None)


def _coarse_inputs(levels):
    prev, nxt = _smooth_scene().frames()
    _, z0, vf, _, z1, vb = check_pair(prev, nxt)
    down = lambda v, z: coarse.downsample(jnp.asarray(v), jnp.asarray(z), levels, 0.05)  # noqa: E731
    (cf, zf), (cb, zb) = down(vf, z0), down(vb, z1)
    sides = coarse_search.sides(cf[..., :2], jnp.stack([zf, cf[..., 2]], -1), cb[..., :2], jnp.stack([zb, cb[..., 2]], -1))
    return sides, cf, vf, z0


@pytest.mark.parametrize("levels", [1, 2])
def test_coarse_loop_equals_a_python_loop_of_bilinear_steps(levels):
    """The plain seed at the coarse level (fori_loop of window lookups) against q_1 = p - s V[p] and m - 1
    steps of sample.bilinear in a Python loop."""
    sides, cf, _, _ = _coarse_inputs(levels)
    hc, wc = cf.shape[:2]
    s, m = 0.75, 3
    got = coarse_search.search(sides[0], hc, wc, s, ("plain",), m, jnp.zeros((hc * wc, 2)), 0.0, 0.5, 0.05)
    p = np.asarray(pixel_centers(hc, wc)).reshape(-1, 2)
    flow = jnp.asarray(cf[..., :2])
    q = p - s * np.asarray(cf[..., :2]).reshape(-1, 2)
    for _ in range(m - 1):
        q = p - s * np.asarray(bilinear(flow, jnp.asarray(q)))
    np.testing.assert_allclose(np.asarray(got.disp), p - q, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("levels", [1, 2])
@pytest.mark.parametrize("alpha", [0.25, 0.75])
def test_coarse_solution_upsampled_is_near_the_full_fixed_point(levels, alpha):
    """Every seed at the coarse level, the best upsampled: within 0.15 px of the full search's q (10
    iterations) off a 4-pixel border band on smooth exact flows (stated tolerance: one refining step of the
    final lookup takes it to ~0.01 px, the next test)."""
    sides, cf, vf, z0 = _coarse_inputs(levels)
    h, w = z0.shape
    hc, wc = cf.shape[:2]
    ref = np.asarray(search_frame(jnp.asarray(vf), jnp.asarray(z0), alpha, iterations=10).pos)
    ch = coarse_search.search(sides[0], hc, wc, alpha, ("plain", "dual"), 3, jnp.zeros((hc * wc, 2)), 0.0, 0.5, 0.05)
    assert bool(jnp.all(ch.converged))
    q = np.asarray(pixel_centers(h, w)) - 2 ** levels * np.asarray(coarse.upsample(ch.disp.reshape(hc, wc, 2), levels, h, w))
    assert np.abs(q - ref)[4:-4, 4:-4].max() < 0.15


@pytest.mark.parametrize("near_only", [False, True])
@pytest.mark.parametrize("levels", [1, 2, 3])
def test_coarse_only_frames_match_the_full_search_on_smooth_flows(levels, near_only):
    """The whole B-frame on exact smooth flows: the default kernel's colours within 2e-3 off a 4-pixel
    border band (the colour read one refining step from the upsampled start), no failures; with
    ``coarse_near_only`` the nearer I-frame's pair alone where the coarse level agrees."""
    prev, nxt = _smooth_scene().frames()
    ref = _run(prev, nxt, 4, SearchParams())
    got = _run(prev, nxt, 4, SearchParams(coarse_levels=levels, coarse_only=True, coarse_near_only=near_only))
    assert not got.fail[:, 4:-4, 4:-4].any()
    np.testing.assert_allclose(got.rgb[:, 4:-4, 4:-4], ref.rgb[:, 4:-4, 4:-4], atol=2e-3)


def _psnr(x, g):
    return 10 * np.log10(1.0 / np.mean((x - g) ** 2))


@pytest.mark.parametrize("levels,near_only,max_db", [(1, False, 0.3), (2, False, 0.8), (1, True, 0.1), (2, True, 0.3)])
def test_coarse_only_with_an_occluder_stays_near_the_default(levels, near_only, max_db):
    """A moving foreground rectangle over a zooming background (demo_scene): inside PSNR against the exact
    ground truth within ``max_db`` of the default kernel's at every alpha (measured: -0.17 dB at k = 1,
    -0.6 dB at k = 2; with ``coarse_near_only`` -0.01 and -0.12 dB), the same failed pixels, and fewer
    pixels through the full search at k = 1 without ``coarse_near_only``."""
    scene = demo_scene(64, 96)
    prev, nxt = scene.frames()
    gts = scene.ground_truth(4)
    ref = _run(prev, nxt, 4, SearchParams())
    got = _run(prev, nxt, 4, SearchParams(coarse_levels=levels, coarse_only=True, coarse_near_only=near_only))
    inner = (slice(4, -4), slice(4, -4))
    for i in range(3):
        assert _psnr(got.rgb[i][inner], gts[i][inner]) > _psnr(ref.rgb[i][inner], gts[i][inner]) - max_db, i
    np.testing.assert_array_equal(got.fail, ref.fail)
    if levels == 1 and not near_only:
        assert (got.extra_count < ref.extra_count).all()


@pytest.mark.parametrize("near_only", [False, True])
def test_coarse_only_compiles_once_for_new_frames(near_only):
    """Two different frame pairs of one size and different alphas: the B-frame programs trace once."""
    params = SearchParams(coarse_levels=2, coarse_only=True, coarse_near_only=near_only)
    a = LayeredScene(height=24, width=40, bg_shift=(2.0, 1.0), fg_box=(8.0, 6.0, 18.0, 18.0), fg_velocity=(5.0, 2.0))
    b = dataclasses.replace(a, bg_shift=(-3.0, 0.5), fg_velocity=(-4.0, 3.0), light_change=0.2)
    _run(*a.frames(), 4, params)
    before = kernel.TRACES["interval"]
    _run(*b.frames(), 4, params)
    _run(*a.frames(), 3, params)
    assert kernel.TRACES["interval"] == before


def test_coarse_only_stays_finite_at_infinite_depth():
    scene = LayeredScene(height=20, width=30, bg_shift=(3.0, -1.0), bg_depth=np.inf, fg_box=(6.0, 5.0, 15.0, 14.0),
                         fg_velocity=(5.0, 2.0), light_change=0.2)
    for levels in (1, 2, 3):
        for near_only in (False, True):
            out = _run(*scene.frames(), 4, SearchParams(coarse_levels=levels, coarse_only=True, coarse_near_only=near_only))
            assert np.isfinite(out.rgb).all()


def test_dilate_and_to_pixels():
    m = np.zeros((4, 5), bool)
    m[1, 1] = True
    d = np.asarray(coarse_search.dilate(jnp.asarray(m)))
    assert d[:3, :3].all() and d.sum() == 9
    px = np.asarray(coarse_search.to_pixels(jnp.arange(20).reshape(20), 1, 7, 9)).reshape(7, 9)
    assert px[0, 0] == 0 and px[1, 1] == 0 and px[2, 3] == 6 and px[6, 8] == 19


@pytest.mark.parametrize("kw", [dict(coarse_only=True), dict(coarse_levels=1, coarse_only=1),
                                dict(coarse_levels=1, coarse_only=True, coarse_all_seeds="yes"),
                                dict(coarse_levels=1, coarse_near_only=True)])
def test_bad_coarse_only_settings_refuse(kw):
    with pytest.raises(ValueError):
        SearchParams(**kw)
