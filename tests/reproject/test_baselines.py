"""Baselines (reverse reprojection, forward splatting, crossfade, ffmpeg minterpolate) and the evaluate table."""
import numpy as np
import pytest

from reproject import baselines as bl
from reproject.evaluate import METHODS, evaluate, format_table, summarize, sweep
from reproject.params import SearchParams
from reproject.synthetic import LayeredScene, demo_scene

H, W = 32, 48


def _shift_scene():
    rng = np.random.default_rng(0)
    tex = rng.random((H, W + 8, 3)).astype(np.float32)
    rgb0, rgb1 = tex[:, 8:8 + W], tex[:, 0:W]  # content moves right by 8 px
    vf = np.zeros((H, W, 3), np.float32)
    vf[..., 0] = 8.0
    return tex, rgb0, rgb1, vf


def test_forward_splat_integer_shift_and_holes():
    tex, rgb0, _, vf = _shift_scene()
    out = bl.forward_splat(rgb0, np.full((H, W), 3.0, np.float32), vf, 0.5)
    rgb, fail = np.asarray(out.rgb), np.asarray(out.fail)
    np.testing.assert_array_equal(rgb[:, 4:], rgb0[:, :W - 4])  # shifted right by alpha * 8 = 4 px
    assert fail[:, :4].all() and not fail[:, 4:].any()  # nothing lands on the first 4 columns
    np.testing.assert_array_equal(rgb[:, :4], rgb0[:, :4])  # holes keep I_t


def test_forward_splat_z_test_keeps_the_nearer_splat():
    h, w = 4, 6
    rgb0 = np.zeros((h, w, 3), np.float32)
    rgb0[:, 1] = [1, 0, 0]  # near pixel moving onto column 3
    rgb0[:, 3] = [0, 1, 0]  # far pixel staying on column 3
    z = np.full((h, w), 9.0, np.float32)
    z[:, 1], z[:, 3] = 2.0, 5.0
    vf = np.zeros((h, w, 3), np.float32)
    vf[:, 1, 0] = 2.0
    out = bl.forward_splat(rgb0, z, vf, 1.0)
    np.testing.assert_array_equal(np.asarray(out.rgb)[:, 3], np.broadcast_to([1.0, 0, 0], (h, 3)))
    # background at +inf moving off screen: finite result, holes flagged
    zinf = np.full((h, w), np.inf, np.float32)
    far = bl.forward_splat(rgb0, zinf, np.full((h, w, 3), 1e30, np.float32), 0.5)
    assert np.isfinite(np.asarray(far.rgb)).all() and np.asarray(far.fail).all()


def test_reverse_reprojection_and_crossfade():
    tex, rgb0, rgb1, vf = _shift_scene()
    out = bl.reverse_reprojection(rgb0, np.full((H, W), 3.0, np.float32), vf, 0.5)
    np.testing.assert_allclose(np.asarray(out.rgb)[:, 4:], rgb0[:, :W - 4], atol=1e-6)
    assert np.asarray(out.fail)[:, :4].all() and not np.asarray(out.fail)[:, 4:].any()
    cf = bl.crossfade(rgb0, rgb1, 0.25)
    np.testing.assert_allclose(np.asarray(cf.rgb), 0.75 * rgb0 + 0.25 * rgb1, atol=1e-6)
    assert not np.asarray(cf.fail).any()


def test_srgb_decode_inverts_encode():
    from frames.metrics import srgb_encode

    x = np.linspace(0, 1, 101)
    np.testing.assert_allclose(bl.srgb_decode(srgb_encode(x)), x, atol=1e-9)


def test_ffmpeg_minterpolate_returns_n_minus_1_linear_frames():
    try:
        bl.ffmpeg_exe()
    except bl.FFmpegUnavailable as exc:
        pytest.skip(str(exc))
    scene = demo_scene(H, W)
    prev, nxt = scene.frames()
    frames = bl.ffmpeg_minterpolate(prev.rgb, nxt.rgb, 3)
    assert len(frames) == 2
    for f in frames:
        assert f.shape == (H, W, 3) and f.dtype == np.float32 and np.isfinite(f).all()
        assert f.min() >= 0 and f.max() <= 1
    flat = np.full((H, W, 3), 0.2, np.float32)  # a still, flat image survives the 8-bit round trip
    out = bl.ffmpeg_minterpolate(flat, flat, 2)
    np.testing.assert_allclose(out[0], flat, atol=0.01)


def test_evaluate_table_has_every_method_and_key():
    scene = LayeredScene(height=16, width=24, bg_shift=(1.0, 0.5), fg_box=(6, 4, 12, 10), fg_velocity=(3, 1))
    prev, nxt = scene.frames()
    gts = scene.ground_truth(3)
    try:
        bl.ffmpeg_exe()
        methods = METHODS
    except bl.FFmpegUnavailable:
        methods = tuple(m for m in METHODS if m != "minterpolate")
    rows = evaluate(prev, nxt, gts, repeats=2, methods=methods)
    assert [(r["method"], r["k"]) for r in rows] == [(m, k) for m in methods for k in (1, 2)]
    for r in rows:
        assert set(r) >= {"method", "k", "alpha", "psnr", "flip", "fail_fraction", "ms", "ms_min", "ms_max"}
        assert r["ms_min"] <= r["ms"] <= r["ms_max"] and np.isfinite(r["psnr"]) and 0 <= r["flip"] <= 1
    by = {s["method"]: s for s in summarize(rows)}
    assert by["bidirectional"]["psnr"] > by["crossfade"]["psnr"]
    assert "bidirectional" in format_table(summarize(rows))
    sw = sweep(prev, nxt, gts, {"m1": SearchParams(eps1=0.3)})  # eps1 is traced: no recompilation
    assert [r["method"] for r in sw] == ["m1", "m1"]
    with pytest.raises(ValueError, match="ground truth"):
        evaluate(prev, nxt, [np.zeros((2, 2, 3))])


def test_missing_ffmpeg_raises_a_clear_error_and_evaluate_skips(monkeypatch):
    import imageio_ffmpeg

    def gone():
        raise RuntimeError("No ffmpeg exe could be found")

    monkeypatch.setattr(imageio_ffmpeg, "get_ffmpeg_exe", gone)
    with pytest.raises(bl.FFmpegUnavailable, match="ffmpeg is not available"):
        bl.ffmpeg_minterpolate(np.zeros((4, 4, 3)), np.zeros((4, 4, 3)), 2)
    scene = LayeredScene(height=8, width=8, bg_shift=(1.0, 0.0))
    prev, nxt = scene.frames()
    with pytest.warns(UserWarning, match="minterpolate skipped"):
        rows = evaluate(prev, nxt, scene.ground_truth(2), methods=("crossfade", "minterpolate"), repeats=1, with_flip=False)
    assert [r["method"] for r in rows] == ["crossfade"]
