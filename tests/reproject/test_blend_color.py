"""The blend's colour-consistency test (SearchParams.color_tol): it marks failed exactly the blended pixels
whose two I-frame colours disagree, keeps their blended colour, and hands exactly them to a re-render."""
import numpy as np
import pytest

from frames.exr import FrameBuffers
from reproject import blend
from reproject.interpolate import interpolate
from reproject.params import SearchParams
from reproject.synthetic import LayeredScene

H, W = 32, 48
SHIFT = (2.0, -2.0)  # pixels per interval: at alpha = 1/2 every search ends on a pixel centre (exact lookups)


def _disagree_np(c_t, c_t1):
    """The rule's quantity, written out in float64 numpy (independent of blend.color_disagree)."""
    c_t, c_t1 = np.asarray(c_t, np.float64), np.asarray(c_t1, np.float64)
    return np.max(np.abs(c_t - c_t1) / np.sqrt((0.5 * (c_t + c_t1)) ** 2 + 0.01), axis=-1)


def _shadowed_pair(light_change=0.1, shadow=0.3):
    """Translating background, the whole scene 10 % brighter at t + 1 (the light moved a little) and a
    shadow that appears in frame t + 1 over a rectangle of its pixels (it does not follow the surface)."""
    sc = LayeredScene(height=H, width=W, bg_shift=SHIFT, light_change=light_change)
    prev, nxt = sc.frames()
    rgb1 = nxt.rgb.copy()
    rgb1[8:20, 14:30] *= shadow
    return prev, FrameBuffers(rgb1, nxt.depth, None, nxt.bwd)


def _expected(prev, nxt, tol):
    """Pixels both searches reach (sources p -/+ SHIFT/2 on screen) whose colour pair disagrees."""
    sx, sy = int(SHIFT[0] / 2), int(SHIFT[1] / 2)
    y, x = np.mgrid[0:H, 0:W]
    y0, x0, y1, x1 = y - sy, x - sx, y + sy, x + sx
    inside = (y0 >= 0) & (y0 < H) & (x0 >= 0) & (x0 < W) & (y1 >= 0) & (y1 < H) & (x1 >= 0) & (x1 < W)
    c_t = prev.rgb[np.clip(y0, 0, H - 1), np.clip(x0, 0, W - 1)]
    c_t1 = nxt.rgb[np.clip(y1, 0, H - 1), np.clip(x1, 0, W - 1)]
    return inside, inside & (_disagree_np(c_t, c_t1) > tol)


@pytest.mark.parametrize("tol", [0.3, 0.8])
def test_color_test_marks_exactly_the_disagreeing_pixels(tol):
    prev, nxt = _shadowed_pair()
    off = interpolate(prev, nxt, 2, SearchParams(color_tol=0.0))[0]
    on = interpolate(prev, nxt, 2, SearchParams(color_tol=tol))[0]
    both, want = _expected(prev, nxt, tol)
    assert want.sum() > 50 and (both & ~want).sum() > 200  # the case has pixels on both sides of the test
    # Without the test: every pixel both searches reach is blended, nothing else fails there.
    assert np.all(np.isin(off.source[both], [blend.BLEND_FORWARD, blend.BLEND_BACKWARD]))
    assert not (off.source == blend.COLOR_REJECTED).any()
    rejected = on.source == blend.COLOR_REJECTED
    np.testing.assert_array_equal(rejected, want)
    np.testing.assert_array_equal(on.fail, off.fail | want)  # rejected pixels are failed, nothing else changes
    np.testing.assert_array_equal(on.source[~want], off.source[~want])
    np.testing.assert_array_equal(on.rgb, off.rgb)  # the compiled frame keeps the blend there


def test_uniform_light_change_below_tolerance_marks_nothing():
    """A 10 % brighter frame everywhere (the blend follows it linearly) stays blended at tol 0.3; at 0.05 every
    blended pixel bright enough to show it is rejected, as the numpy rule says."""
    prev, nxt = _shadowed_pair(light_change=0.1, shadow=1.0)
    off = interpolate(prev, nxt, 2, SearchParams())[0]
    on = interpolate(prev, nxt, 2, SearchParams(color_tol=0.3))[0]
    np.testing.assert_array_equal(on.fail, off.fail)
    np.testing.assert_array_equal(on.source, off.source)
    tight = interpolate(prev, nxt, 2, SearchParams(color_tol=0.05))[0]
    _, want = _expected(prev, nxt, 0.05)
    assert want.sum() > 100
    np.testing.assert_array_equal(tight.source == blend.COLOR_REJECTED, want)


def test_rerender_fallback_gets_exactly_the_rejected_and_failed_pixels():
    prev, nxt = _shadowed_pair()
    calls = []

    def fallback(mask, alpha):
        calls.append(mask.copy())
        return np.full((H, W, 3), 7.0, np.float32)

    base = interpolate(prev, nxt, 2, SearchParams(color_tol=0.3))[0]
    out = interpolate(prev, nxt, 2, SearchParams(color_tol=0.3), fallback=fallback)[0]
    assert len(calls) == 1
    np.testing.assert_array_equal(calls[0], base.fail)
    assert (base.source == blend.COLOR_REJECTED).sum() > 50
    np.testing.assert_array_equal(out.rgb[base.fail], 7.0)
    np.testing.assert_array_equal(out.rgb[~base.fail], base.rgb[~base.fail])


def test_batch_fallback_gets_every_failed_frame_in_one_call_and_splits_its_time():
    """A fallback with ``many``: one call per interval with the frames that have failed pixels (masks
    equal to the per-frame calls'), images replace exactly those pixels, and the call's wall time is
    split over the frames by the costs it reports."""
    prev, nxt = _shadowed_pair()

    class Batch:
        def __init__(self):
            self.calls = []

        def __call__(self, mask, alpha):  # pragma: no cover - interpolate must use many()
            raise AssertionError("per-frame call on a batch fallback")

        def many(self, masks, alphas):
            self.calls.append(([m.copy() for m in masks], list(alphas)))
            return [np.full((H, W, 3), 1.0 + a, np.float32) for a in alphas], [1.0 if a < 0.5 else 3.0 for a in alphas]

    singles = []
    base = interpolate(prev, nxt, 4, SearchParams(color_tol=0.3),
                       fallback=lambda m, a: (singles.append((m.copy(), a)), np.zeros((H, W, 3), np.float32))[1])
    fb = Batch()
    out = interpolate(prev, nxt, 4, SearchParams(color_tol=0.3), fallback=fb)
    assert len(fb.calls) == 1
    masks, alphas = fb.calls[0]
    assert alphas == [a for _, a in singles] and len(singles) >= 2
    for m, (m1, _) in zip(masks, singles):
        np.testing.assert_array_equal(m, m1)
    for bf, b0 in zip(out, base):
        if bf.fail.any():
            np.testing.assert_array_equal(bf.rgb[bf.fail], 1.0 + bf.alpha)
        np.testing.assert_array_equal(bf.fail, b0.fail)
        np.testing.assert_array_equal(bf.rgb[~bf.fail], b0.rgb[~b0.fail])  # the kernel's own colours
    shown = [bf for bf in out if bf.fail.any()]
    total = sum(bf.fallback_ms for bf in shown)
    assert total > 0
    for bf in shown:
        cost = 1.0 if bf.alpha < 0.5 else 3.0
        np.testing.assert_allclose(bf.fallback_ms, total * cost / sum(1.0 if b.alpha < 0.5 else 3.0 for b in shown),
                                   rtol=1e-9)
        assert bf.ms == pytest.approx(bf.reproject_ms + bf.fallback_ms)


def test_color_disagree_matches_numpy_and_is_off_at_zero():
    rng = np.random.default_rng(0)
    c0 = rng.uniform(0, 2, (500, 3)).astype(np.float32)
    c1 = (c0 * rng.uniform(0.5, 1.5, (500, 3))).astype(np.float32)
    for tol in (0.1, 0.4):
        got = np.asarray(blend.color_disagree(c0, c1, tol))
        d = _disagree_np(c0, c1)
        keep = np.abs(d - tol) > 1e-5  # float32 against float64 at the threshold itself
        np.testing.assert_array_equal(got[keep], (d > tol)[keep])
    assert not np.asarray(blend.color_disagree(c0, c1, 0.0)).any()


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_bad_color_tol_is_one_line_error(bad):
    with pytest.raises(ValueError, match="color_tol"):
        SearchParams(color_tol=bad)


# ---- silhouette test (SearchParams.silhouettes) ----


def _sampled_edges():
    """A static box (depth 5) over a background (depth 10), flows zero, whose sampled extent changes between
    the I-frames: its right column (x = 30) is lost at t + 1 (an edge receding past the pixel centres) and a
    column on its left (x = 9) is gained (an edge arriving)."""
    rng = np.random.default_rng(1)
    rgb0 = rng.uniform(0.2, 1.0, (H, W, 3)).astype(np.float32)
    rgb1 = rgb0.copy()
    z0 = np.full((H, W), 10.0, np.float32)
    z0[6:26, 10:31] = 5.0
    z1 = np.full((H, W), 10.0, np.float32)
    z1[6:26, 9:30] = 5.0
    flow = np.zeros((H, W, 3), np.float32)
    want = np.zeros((H, W), bool)
    want[6:26, 30] = want[6:26, 9] = True
    return FrameBuffers(rgb0, z0, flow, None), FrameBuffers(rgb1, z1, None, flow), want


@pytest.mark.parametrize("n", [2, 4])
def test_silhouette_rule_marks_exactly_the_edge_pixels(n):
    prev, nxt, want = _sampled_edges()
    for off, on in zip(interpolate(prev, nxt, n, SearchParams()), interpolate(prev, nxt, n, SearchParams(silhouettes="reject"))):
        assert not off.fail.any()  # everything converges: the edges show the nearer surface
        np.testing.assert_array_equal(off.source[want] >= blend.ONLY_FORWARD, True)
        np.testing.assert_array_equal(on.source == blend.SILHOUETTE, want)
        np.testing.assert_array_equal(on.fail, want)
        np.testing.assert_array_equal(on.rgb, off.rgb)


@pytest.mark.parametrize("n", [2, 4])
def test_mixed_silhouettes_blend_the_two_surfaces_in_time(n):
    """silhouettes="mix": the same edge pixels, not failed, shown as (1 - alpha) I_t + alpha I_{t+1} (zero
    flow: both at the pixel itself); every other pixel as with the plain rule."""
    prev, nxt, want = _sampled_edges()
    nxt = nxt._replace(rgb=np.roll(prev.rgb, 5, axis=1) * 0.7)  # another colour at every pixel at t + 1
    for k, (off, mix) in enumerate(zip(interpolate(prev, nxt, n, SearchParams()),
                                       interpolate(prev, nxt, n, SearchParams(silhouettes="mix"))), 1):
        a = k / n
        np.testing.assert_array_equal(mix.source == blend.SILHOUETTE_MIXED, want)
        assert not mix.fail.any()
        np.testing.assert_allclose(mix.rgb[want], (1 - a) * prev.rgb[want] + a * nxt.rgb[want], atol=1e-6)
        # the same rule elsewhere; two compiled programs may round the blend's multiply-add differently (1 ulp)
        np.testing.assert_allclose(mix.rgb[~want], off.rgb[~want], rtol=0, atol=1e-6)


def test_mixed_silhouettes_lower_the_error_at_random_subpixel_edges():
    """Against the synthetic scenes' exact frames at alpha = 1/2: over boxes at random sub-pixel positions and
    velocities (some over a moving background), the time blend's squared error on the edge pixels it
    changes is well below nearer-wins' (the expected-colour argument of reproject.blend)."""
    rng = np.random.default_rng(7)
    err = {"nearer": 0.0, "mix": 0.0}
    count = 0
    for trial in range(16):
        x0, y0 = rng.uniform(8, 12), rng.uniform(6, 9)
        sc = LayeredScene(height=H, width=W, fg_box=(x0, y0, x0 + 20.3, y0 + 14.7), fg_depth=5.0,
                          fg_velocity=tuple(rng.uniform(-1.5, 1.5, 2)),
                          bg_shift=(rng.uniform(-1.5, 1.5), 0.0) if trial % 2 else (0.0, 0.0))
        prev, nxt = sc.frames()
        gt = sc.ground_truth(2)[0]
        out = {m: interpolate(prev, nxt, 2, SearchParams(silhouettes=m))[0] for m in err}
        sel = out["mix"].source == blend.SILHOUETTE_MIXED
        count += int(sel.sum())
        for m in err:
            err[m] += float(np.square(out[m].rgb - gt)[sel].sum())
    assert count > 100
    assert err["mix"] < 0.9 * err["nearer"], err  # measured 0.83 (16 boxes); nearer-wins would give 1


def test_silhouette_rule_keeps_an_occluder_moving_on_pixel_centres():
    """A box moving 2 px per interval over a static background: at alpha = 1/2 its every point lands on the
    box in the other frame, so nothing is a receding edge (arriving and leaving box edges stay as they were)."""
    sc = LayeredScene(height=H, width=W, fg_box=(10, 8, 26, 22), fg_velocity=(2.0, 0.0), fg_depth=5.0)
    prev, nxt = sc.frames()
    off = interpolate(prev, nxt, 2, SearchParams())[0]
    on = interpolate(prev, nxt, 2, SearchParams(silhouettes="reject"))[0]
    assert (off.source >= blend.ONLY_FORWARD).sum() > 20  # there are pixels shown from one side
    assert not (on.source == blend.SILHOUETTE).any()
    np.testing.assert_array_equal(on.fail, off.fail)


@pytest.mark.parametrize("mode, code", [("reject", blend.SILHOUETTE), ("mix", blend.SILHOUETTE_MIXED)])
def test_silhouette_rule_dense_reference_agrees(mode, code):
    """The dense reference kernel (reproject.dense) applies the same rule."""
    from reproject.dense import frame_fn

    prev, nxt, want = _sampled_edges()
    import jax.numpy as jnp
    z = jnp.zeros((H, W, 2), jnp.float32)
    out = frame_fn(prev.rgb, prev.depth, prev.fwd, nxt.rgb, nxt.depth, nxt.bwd, 0.5, z, z, 0.0, 0.0,
                   SearchParams(silhouettes=mode, latest=False))
    np.testing.assert_array_equal(np.asarray(out.source) == code, want)


@pytest.mark.parametrize("bad", [True, "on", ""])
def test_bad_silhouettes_is_one_line_error(bad):
    with pytest.raises(ValueError, match="silhouettes must be one of"):
        SearchParams(silhouettes=bad)


def test_frame_file_channels_keep_fail_for_unconverged_pixels(tmp_path):
    # docs/design.md: a frame file's `fail` is 1 where no search converged; pixels a rule rejected (and the
    # fallback re-shaded) go to the added `rejected` channel, so the contract's meaning is unchanged.
    from frames.exr import read_frame
    from reproject.run import run_interpolation
    from frames.exr import write_frame

    prev, nxt = _shadowed_pair()
    out = interpolate(prev, nxt, 2, SearchParams(color_tol=0.3))[0]
    ch = out.frame_channels()
    np.testing.assert_array_equal(ch["fail"] > 0, out.source == blend.FAILED)
    np.testing.assert_array_equal(ch["rejected"] > 0, out.source == blend.COLOR_REJECTED)
    np.testing.assert_array_equal((ch["fail"] > 0) | (ch["rejected"] > 0), out.fail)
    assert (ch["rejected"] > 0).sum() > 50 and not ((ch["fail"] > 0) & (ch["rejected"] > 0)).any()
    # The same through the interpolate command's writer.
    pa, pb = tmp_path / "a.exr", tmp_path / "b.exr"
    write_frame(pa, {"R": prev.rgb[..., 0], "G": prev.rgb[..., 1], "B": prev.rgb[..., 2], "Z": prev.depth,
                     "fwd.X": prev.fwd[..., 0], "fwd.Y": prev.fwd[..., 1], "fwd.Z": prev.fwd[..., 2]})
    write_frame(pb, {"R": nxt.rgb[..., 0], "G": nxt.rgb[..., 1], "B": nxt.rgb[..., 2], "Z": nxt.depth,
                     "bwd.X": nxt.bwd[..., 0], "bwd.Y": nxt.bwd[..., 1], "bwd.Z": nxt.bwd[..., 2]})
    rec = run_interpolation(pa, pb, 2, tmp_path / "out", SearchParams(color_tol=0.3))
    got = read_frame(tmp_path / "out" / "b_1.exr", required=("R", "G", "B", "fail", "rejected"))
    np.testing.assert_array_equal(got["fail"], ch["fail"])
    np.testing.assert_array_equal(got["rejected"], ch["rejected"])
    assert rec["frames"][0]["fail_fraction"] == pytest.approx(float(np.mean(ch["fail"] > 0)))
    assert rec["frames"][0]["rejected_fraction"] == pytest.approx(float(np.mean(ch["rejected"] > 0)))
