"""B-frames: exactness on motions bilinear sampling reproduces, visibility rules, robustness, fallbacks, API."""

import numpy as np
import pytest

from frames.exr import FrameBuffers
from reproject import blend
from reproject.interpolate import interpolate, reproject_alpha
from reproject.params import SearchParams
from reproject.synthetic import LayeredScene, demo_scene
from tests.reproject.test_numpy_reference import reproject_ref, search_ref

H, W = 32, 48


def _const_flow(h, w, dx, dy, dz=0.0):
    f = np.zeros((h, w, 3), np.float32)
    f[..., 0], f[..., 1], f[..., 2] = dx, dy, dz
    return f


def _pair(rgb0, rgb1, vf, vb, z0=None, z1=None):
    h, w = rgb0.shape[:2]
    z0 = np.full((h, w), 4.0, np.float32) if z0 is None else np.asarray(z0, np.float32)
    z1 = np.full((h, w), 4.0, np.float32) if z1 is None else np.asarray(z1, np.float32)
    return (FrameBuffers(np.asarray(rgb0, np.float32), z0, np.asarray(vf, np.float32), None),
            FrameBuffers(np.asarray(rgb1, np.float32), z1, None, np.asarray(vb, np.float32)))


def _ramp(q):
    x, y = q[..., 0], q[..., 1]
    return np.stack([0.02 * x + 0.01 * y + 0.1, 0.5 - 0.005 * x + 0.015 * y, 0.03 * x - 0.02 * y + 1.0], -1)


def _grid(h, w):
    y, x = np.meshgrid(np.arange(h) + 0.5, np.arange(w) + 0.5, indexing="ij")
    return np.stack([x, y], -1)


# --- exactness ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("scene", ["demo", "random_flow"])
def test_alpha_0_and_1_give_the_i_frames_exactly(scene):
    if scene == "demo":
        prev, nxt = demo_scene(H, W).frames()
    else:  # arbitrary (inconsistent) flows, one depth everywhere
        rng = np.random.default_rng(0)
        prev, nxt = _pair(rng.random((H, W, 3)), rng.random((H, W, 3)),
                          rng.normal(0, 3, (H, W, 3)) * [1, 1, 0], rng.normal(0, 3, (H, W, 3)) * [1, 1, 0])
    f0 = reproject_alpha(prev, nxt, 0.0)
    f1 = reproject_alpha(prev, nxt, 1.0)
    assert np.array_equal(f0.rgb, prev.rgb) and not f0.fail.any()
    assert np.array_equal(f1.rgb, nxt.rgb) and not f1.fail.any()


def test_zero_flow_is_identity_and_crossfade():
    rng = np.random.default_rng(1)
    a, b = rng.random((H, W, 3)), rng.random((H, W, 3))
    zero = np.zeros((H, W, 3))
    same = interpolate(*_pair(a, a, zero, zero), 4)
    for f in same:
        np.testing.assert_allclose(f.rgb, a, atol=1e-6)
        assert f.fail_fraction == 0.0
    diff = interpolate(*_pair(a, b, zero, zero), 4)
    assert [f.alpha for f in diff] == [0.25, 0.5, 0.75] and [f.k for f in diff] == [1, 2, 3]
    for f in diff:
        np.testing.assert_allclose(f.rgb, (1 - f.alpha) * a + f.alpha * b, atol=1e-6)


@pytest.mark.parametrize("color_filter", ["bilinear", "nearest"])
def test_integer_translation_is_reproduced_exactly_away_from_borders(color_filter):
    rng = np.random.default_rng(2)
    dx, dy, n = 8, -4, 4
    tex = rng.random((H + 8, W + 16, 3)).astype(np.float32)
    frame = lambda tau: tex[4 - int(tau * dy):4 - int(tau * dy) + H, 8 - int(tau * dx):8 - int(tau * dx) + W]
    prev, nxt = _pair(frame(0), frame(1), _const_flow(H, W, dx, dy), _const_flow(H, W, -dx, -dy))
    frames = interpolate(prev, nxt, n, SearchParams(color_filter=color_filter))
    m = 9  # sources of interior pixels stay on screen in both frames
    for f in frames:
        exp = frame(f.alpha)  # alpha * (dx, dy) is an integer shift
        np.testing.assert_allclose(f.rgb[m:-m, m:-m], exp[m:-m, m:-m], atol=1e-6)
        assert not f.fail[m:-m, m:-m].any()


def test_subpixel_translation_of_a_linear_ramp_is_exact():
    d = np.array([1.3, 0.7])
    light = 0.2  # I_{t+1} is 20% brighter: the blend weights are checked too
    q = _grid(H, W)
    prev, nxt = _pair(_ramp(q), (1 + light) * _ramp(q - d), _const_flow(H, W, *d), _const_flow(H, W, *(-d)))
    for f in interpolate(prev, nxt, 3):
        exp = (1 + light * f.alpha) * _ramp(q - f.alpha * d)
        np.testing.assert_allclose(f.rgb[3:-3, 3:-3], exp[3:-3, 3:-3], atol=2e-5)


def test_whole_pipeline_matches_numpy_reference_on_tiny_image():
    rng = np.random.default_rng(3)
    h, w = 6, 7
    q = _grid(h, w)
    vf = np.stack([1.5 + 0.2 * np.sin(q[..., 1]), -0.8 + 0.1 * q[..., 0], rng.uniform(-0.2, 0.2, (h, w))], -1)
    vb = np.stack([-1.4 + 0.1 * np.cos(q[..., 0]), 0.9 - 0.05 * q[..., 1], rng.uniform(-0.2, 0.2, (h, w))], -1)
    z0, z1 = rng.uniform(2, 4, (h, w)), rng.uniform(2, 4, (h, w))
    z0[0, :3], z1[5, 4:] = np.inf, np.inf
    prev, nxt = _pair(rng.random((h, w, 3)), rng.random((h, w, 3)), vf, vb, z0, z1)
    params = SearchParams(latest=False)
    for alpha in (0.3, 0.7):
        got = reproject_alpha(prev, nxt, alpha, params)
        ref, ref_fail = reproject_ref(prev.rgb, prev.depth, prev.fwd, nxt.rgb, nxt.depth, nxt.bwd, alpha,
                                      params.eps1, params.eps2, params.iterations, dual=True)
        assert np.array_equal(got.fail, ref_fail)
        np.testing.assert_allclose(got.rgb, ref, atol=1e-5)


# --- visibility ---------------------------------------------------------------------------------------------

def test_disocclusion_takes_colour_from_the_side_where_the_surface_is_visible():
    x0, x1 = 12.0, 24.0
    scene = LayeredScene(height=H, width=W, fg_box=(x0, 8.0, x1, 24.0), fg_velocity=(12.0, 0.0), light_change=0.5)
    prev, nxt = scene.frames()
    f = reproject_alpha(prev, nxt, 0.5)
    gt, _, fg = scene.render(0.5)
    rows = slice(9, 23)
    uncovered = slice(int(x0) + 1, int(x0) + 5)  # covered at t, background at t + alpha and t + 1
    to_cover = slice(int(x1) + 7, int(x1) + 11)  # background at t and t + alpha, covered at t + 1
    np.testing.assert_allclose(f.rgb[rows, uncovered], nxt.rgb[rows, uncovered], atol=1e-6)
    assert np.all(f.source[rows, uncovered] == blend.ONLY_BACKWARD)
    np.testing.assert_allclose(f.rgb[rows, to_cover], prev.rgb[rows, to_cover], atol=1e-6)
    assert np.all(f.source[rows, to_cover] == blend.ONLY_FORWARD)
    inner = slice(int(x0) + 7, int(x1) + 5)  # foreground at t + alpha, seen in both frames: blended
    assert np.all(fg[rows, inner])
    np.testing.assert_allclose(f.rgb[rows, inner], gt[rows, inner], atol=1e-5)
    assert not f.fail.any()


def test_depth_rule_picks_the_nearer_surface_and_blends_equal_depths():
    eps2 = SearchParams().eps2
    red, green = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    h, w = 6, 8
    z0, z1 = np.full((h, w), 3.0), np.full((h, w), 3.0)  # columns 6, 7: equal -> blend
    z0[:, 0], z1[:, 0] = 2.0, 5.0  # nearer at t
    z0[:, 1], z1[:, 1] = 5.0, 2.0  # nearer at t + 1
    z0[:, 2], z1[:, 2] = 3.0, 3.0 * (1 + 0.5 * eps2)  # within tolerance: same surface
    z0[:, 3], z1[:, 3] = np.inf, 4.0  # background against a surface
    z0[:, 4], z1[:, 4] = np.inf, np.inf  # background in both
    z0[:, 5], z1[:, 5] = 3.0, 3.0 * (1 + 2 * eps2)  # outside tolerance
    zero = np.zeros((h, w, 3))
    prev, nxt = _pair(np.broadcast_to(red, (h, w, 3)), np.broadcast_to(green, (h, w, 3)), zero, zero, z0, z1)
    a = 0.25
    f = reproject_alpha(prev, nxt, a)
    mix = (1 - a) * red + a * green
    exp = [red, green, mix, green, mix, red, mix, mix]
    for j, e in enumerate(exp):
        np.testing.assert_allclose(f.rgb[:, j], np.broadcast_to(e, (h, 3)), atol=1e-6, err_msg=f"column {j}")
    assert np.isfinite(f.rgb).all() and not f.fail.any()


# --- robustness ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("mag", [1e30, 3e38, 1e4])
def test_huge_and_off_screen_flows_give_finite_output_and_fail(mag):
    rng = np.random.default_rng(4)
    rgb = rng.random((H, W, 3))
    sign = np.where(rng.random((H, W, 1)) < 0.5, -1.0, 1.0)
    vf = np.concatenate([mag * sign, mag * sign, np.full((H, W, 1), mag)], -1)
    prev, nxt = _pair(rgb, rgb, vf, -vf)
    for a in (0.5, 1e-7, 1 - 1e-7):
        f = reproject_alpha(prev, nxt, a)
        assert np.isfinite(f.rgb).all()
        if a == 0.5:
            assert f.fail.all() and f.fail_fraction == 1.0


def test_flows_pointing_off_screen_fail_everywhere():
    rgb = np.random.default_rng(5).random((H, W, 3))
    prev, nxt = _pair(rgb, rgb, _const_flow(H, W, 1000.0, 0.0), _const_flow(H, W, -1000.0, 0.0))
    for f in interpolate(prev, nxt, 3):
        assert f.fail.all() and np.isfinite(f.rgb).all()


def test_infinite_depth_everywhere_is_finite_and_correct():
    q = _grid(H, W)
    d = np.array([2.0, 1.0])
    inf = np.full((H, W), np.inf)
    prev, nxt = _pair(_ramp(q), _ramp(q - d), _const_flow(H, W, *d), _const_flow(H, W, *(-d)), inf, inf)
    f = reproject_alpha(prev, nxt, 0.5)
    assert np.isfinite(f.rgb).all()
    assert not f.fail[3:-3, 3:-3].any()
    np.testing.assert_allclose(f.rgb[3:-3, 3:-3], _ramp(q - 0.5 * d)[3:-3, 3:-3], atol=2e-5)


def test_alpha_next_to_0_and_1():
    prev, nxt = demo_scene(H, W).frames()
    lo = reproject_alpha(prev, nxt, 1e-7)
    hi = reproject_alpha(prev, nxt, 1 - 1e-7)
    assert np.isfinite(lo.rgb).all() and np.isfinite(hi.rgb).all()
    assert lo.fail_fraction == 0.0 and hi.fail_fraction == 0.0
    np.testing.assert_allclose(lo.rgb, prev.rgb, atol=1e-5)
    np.testing.assert_allclose(hi.rgb, nxt.rgb, atol=1e-5)


@pytest.mark.parametrize("shape", [(1, 1), (1, 9), (9, 1), (7, 5)])
def test_tiny_and_odd_sizes(shape):
    h, w = shape
    rng = np.random.default_rng(6)
    rgb = rng.random((h, w, 3))
    zero = np.zeros((h, w, 3))
    frames = interpolate(*_pair(rgb, rgb, zero, zero), 3)
    for f in frames:
        assert f.rgb.shape == (h, w, 3) and f.fail.shape == (h, w)
        np.testing.assert_allclose(f.rgb, rgb, atol=1e-6)
    moving = interpolate(*_pair(rgb, rgb, _const_flow(h, w, 0.7, -0.4), _const_flow(h, w, -0.7, 0.4)), 3)
    assert all(np.isfinite(f.rgb).all() for f in moving)


# --- fallbacks --------------------------------------------------------------------------------------------------

def test_fallback_callback_replaces_exactly_the_failed_pixels():
    rgb = np.random.default_rng(7).random((H, W, 3))
    vf = np.zeros((H, W, 3))
    vf[:, : W // 2, 0] = 1e6  # left half: both searches leave the screen
    prev, nxt = _pair(rgb, rgb, vf, -vf)
    calls = []

    def rerender(mask, alpha):
        calls.append((mask.copy(), alpha))
        return np.full(mask.shape + (3,), 42.0)

    res = interpolate(prev, nxt, 3)
    cb = interpolate(prev, nxt, 3, fallback=rerender)
    assert [a for _, a in calls] == [1 / 3, 2 / 3]
    for r, c, (mask, _) in zip(res, cb, calls):
        assert np.array_equal(mask, c.fail) and np.array_equal(c.fail, r.fail)
        assert 0.3 < c.fail_fraction < 0.7
        assert np.all(c.rgb[c.fail] == 42.0)
        assert np.array_equal(c.rgb[~c.fail], r.rgb[~r.fail])
    calls.clear()
    zero = np.zeros((H, W, 3))
    interpolate(*_pair(rgb, rgb, zero, zero), 3, fallback=rerender)
    assert calls == []  # nothing failed: never called
    with pytest.raises(ValueError, match="shape"):
        interpolate(prev, nxt, 2, fallback=lambda m, a: np.zeros((2, 2, 3)))


def test_residual_fallback_uses_the_lower_residual_direction():
    # Forward flow leaves the screen (residual inf); backward flow expands about the centre, so its search
    # diverges: near the centre it stays on screen with a finite residual > eps1, elsewhere it leaves too.
    h, w = 9, 11
    c = np.array([w / 2 + 0.25, h / 2 + 0.25])  # not on a pixel centre: no pixel converges
    q = _grid(h, w)
    vb = np.zeros((h, w, 3))
    vb[..., :2] = -2.5 * (q - c)
    vf = _const_flow(h, w, 1e5, 0.0)
    prev, nxt = _pair(np.zeros((h, w, 3)), np.ones((h, w, 3)), vf, vb)
    f = reproject_alpha(prev, nxt, 0.5, SearchParams(dual=False, latest=False))
    assert f.fail.all()
    _, eb, _ = search_ref(vb, nxt.depth, 0.5, q, 3)
    finite = np.isfinite(eb)
    assert 0 < finite.sum() < h * w
    assert np.all(f.rgb[finite] == 1.0)  # backward (I_{t+1}) has the lower residual
    assert np.all(f.rgb[~finite] == 0.0)  # tie at inf: forward for alpha <= 0.5


# --- API ------------------------------------------------------------------------------------------------------------

def test_n_and_input_validation():
    prev, nxt = demo_scene(H, W).frames()
    for bad in (0, -1, 2.5, True, "3"):
        with pytest.raises(ValueError, match="n must be an integer"):
            interpolate(prev, nxt, bad)
    assert interpolate(prev, nxt, 1) == []
    with pytest.raises(ValueError, match="forward flow"):
        interpolate(prev._replace(fwd=None), nxt, 2)
    with pytest.raises(ValueError, match="backward flow"):
        interpolate(prev, nxt._replace(bwd=None), 2)
    small = demo_scene(8, 8).frames()[1]
    with pytest.raises(ValueError, match="sizes differ"):
        interpolate(prev, small, 2)
    nan = prev.rgb.copy()
    nan[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        interpolate(prev._replace(rgb=nan), nxt, 2)
    with pytest.raises(ValueError, match="at least one"):
        SearchParams(plain=False, dual=False, latest=False)
    with pytest.raises(ValueError, match="eps1"):
        SearchParams(eps1=0.0)


def test_latest_frame_seed_chains_through_k():
    # Frame k=2 (alpha=1/2) seeded by frame k=1 (alpha'=1/4) with one iteration equals a plain seed with two
    # iterations: p - (alpha/alpha') (p - q'_1) = p - alpha V[p] = q_1, and likewise backward with (1-a)/(1-a').
    prev, nxt = demo_scene(H, W).frames()
    chained = interpolate(prev, nxt, 4, SearchParams(plain=False, dual=False, latest=True, iterations=1))
    plain2 = reproject_alpha(prev, nxt, 0.5, SearchParams(plain=True, dual=False, latest=False, iterations=2))
    plain1 = reproject_alpha(prev, nxt, 0.5, SearchParams(plain=True, dual=False, latest=False, iterations=1))
    np.testing.assert_allclose(chained[1].rgb, plain2.rgb, atol=1e-5)
    assert not np.allclose(chained[1].rgb, plain1.rgb, atol=1e-5)  # the chain did change the result


def test_batched_equals_sequential_without_latest():
    prev, nxt = demo_scene(6, 7).frames()  # the shape and params of the reference test: one compile fewer
    p = SearchParams(latest=False)
    seq = interpolate(prev, nxt, 4, p)
    bat = interpolate(prev, nxt, 4, p, batch=True)
    for s, b in zip(seq, bat):
        np.testing.assert_allclose(b.rgb, s.rgb, atol=1e-6)
        assert np.array_equal(b.fail, s.fail) and b.ms > 0
    with pytest.raises(ValueError, match="latest"):
        interpolate(prev, nxt, 4, SearchParams(), batch=True)


def test_interpolation_beats_crossfade_on_demo_scene():
    scene = demo_scene(H, W)
    prev, nxt = scene.frames()
    for f, gt in zip(interpolate(prev, nxt, 4), scene.ground_truth(4)):
        fade = (1 - f.alpha) * prev.rgb + f.alpha * nxt.rgb
        assert np.mean((f.rgb - gt) ** 2) < 0.75 * np.mean((fade - gt) ** 2)
        assert f.fail_fraction < 0.01 and f.ms > 0
