"""Frame files (frames/exr.py) and image metrics (frames/metrics.py)."""
from __future__ import annotations

import os

import numpy as np
import pytest

from frames import exr
from frames.exr import FrameFileError, read_buffers, read_frame, write_frame
from frames.metrics import psnr, relmse, relmse_map, srgb_encode, to_png_uint8

H, W = 5, 7
ALL = list(exr.RGB) + list(exr.DIRECT) + list(exr.INDIRECT) + list(exr.FWD) + list(exr.BWD) + ["Z", "fail", "extra.user"]


def _channels(rng, names=ALL) -> dict:
    ch = {}
    for n in names:
        a = rng.normal(0, 3, (H, W)).astype(np.float32)
        if n == "Z":
            a = np.abs(a) + 0.1
            a[0, :3] = np.inf  # background
            a[1, 1] = 0.0
        elif n == "fail":
            a = (a > 0).astype(np.float32)
        elif n in exr.RGB or n.startswith(("direct.", "indirect.")):
            a = np.abs(a)
            a[2, 2] = np.float32(1e-30)  # subnormal-ish tiny values survive bit-exactly
            a[2, 3] = np.float32(3.4e38)
        ch[n] = a
    return ch


def _raw_exr(path, channels: dict) -> None:
    """Write an EXR with OpenEXR directly, bypassing write_frame's validation."""
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, {k: np.ascontiguousarray(v, np.float32) for k, v in channels.items()}).write(str(path))


def test_round_trip_is_bit_exact(tmp_path):
    ch = _channels(np.random.default_rng(0))
    path = tmp_path / "f.exr"
    write_frame(path, ch)
    back = read_frame(path, required=ALL)
    assert set(back) == set(ch)
    for n in ch:
        assert back[n].dtype == np.float32 and back[n].shape == (H, W)
        assert back[n].tobytes() == ch[n].tobytes(), n  # bit exact, +inf in Z included
    assert np.isposinf(back["Z"][0, :3]).all()
    # The file is a plain single-part scanline float EXR for other tools.
    import OpenEXR

    f = OpenEXR.File(str(path), separate_channels=True)
    assert len(f.parts) == 1
    assert f.header()["type"] == OpenEXR.scanlineimage
    assert (os.stat(path).st_mode & 0o777) != 0o600  # not mkstemp's private mode


def test_read_buffers_and_helpers(tmp_path):
    rng = np.random.default_rng(1)
    ch = _channels(rng, list(exr.RGB) + ["Z"] + list(exr.FWD))
    path = tmp_path / "b.exr"
    write_frame(path, ch)
    fb = read_buffers(path, need_fwd=True)
    np.testing.assert_array_equal(fb.rgb, np.stack([ch["R"], ch["G"], ch["B"]], -1))
    np.testing.assert_array_equal(fb.fwd[..., 2], ch["fwd.Z"])
    assert fb.bwd is None
    np.testing.assert_array_equal(fb.depth, ch["Z"])
    with pytest.raises(FrameFileError, match=r"b\.exr.*missing channel 'bwd\.X'"):
        read_buffers(path, need_bwd=True)
    out = exr.buffers_to_channels(fb)
    assert set(out) == set(ch)
    with pytest.raises(FrameFileError, match="expected 3 channels"):
        exr.unstack(exr.RGB, np.zeros((2, 2, 4)))


def test_missing_channel_names_file_and_channel(tmp_path):
    path = tmp_path / "frame_003.exr"
    write_frame(path, {"R": np.zeros((2, 3)), "G": np.zeros((2, 3)), "B": np.zeros((2, 3))})
    with pytest.raises(FrameFileError) as e:
        read_frame(path, required=["R", "G", "B", "Z"])
    msg = str(e.value)
    assert "frame_003.exr" in msg and "'Z'" in msg and "missing" in msg and "\n" not in msg


@pytest.mark.parametrize(
    "bad, words",
    [
        ({"R": np.nan}, "'R' contains NaN"),
        ({"Z": np.nan}, "'Z' contains NaN"),
        ({"fwd.X": np.nan}, "'fwd.X' contains NaN"),
        ({"G": np.inf}, "'G' contains infinite"),
        ({"direct.B": -np.inf}, "'direct.B' contains infinite"),
        ({"bwd.Y": np.inf}, "'bwd.Y' contains infinite"),
        ({"Z": -1.0}, "negative depth"),
        ({"Z": -np.inf}, "negative depth"),
    ],
)
def test_bad_values_rejected_on_write_and_read(tmp_path, bad, words):
    rng = np.random.default_rng(2)
    ch = _channels(rng, list(exr.RGB) + ["Z", "fwd.X", "direct.B", "bwd.Y"])
    (name, value), = bad.items()
    ch[name] = ch[name].copy()
    ch[name][1, 2] = value
    path = tmp_path / "w.exr"
    with pytest.raises(FrameFileError, match=words) as e:
        write_frame(path, ch)
    assert "w.exr" in str(e.value) and "\n" not in str(e.value)
    assert list(tmp_path.iterdir()) == []  # nothing written
    raw = tmp_path / "r.exr"
    _raw_exr(raw, ch)
    with pytest.raises(FrameFileError, match=words) as e:
        read_frame(raw)
    assert "r.exr" in str(e.value) and "\n" not in str(e.value)


def test_unknown_channels_may_be_infinite(tmp_path):
    write_frame(tmp_path / "u.exr", {"R": np.zeros((2, 2)), "G": np.zeros((2, 2)), "B": np.zeros((2, 2)), "user.weight": np.full((2, 2), np.inf)})
    assert np.isposinf(read_frame(tmp_path / "u.exr")["user.weight"]).all()


@pytest.mark.parametrize(
    "channels, words",
    [
        ({"R": np.zeros((4, 5)), "G": np.zeros((4, 6))}, r"'G' has size \(4, 6\), expected \(4, 5\)"),
        ({"R": np.zeros((4, 5, 3))}, r"'R' must be 2-D"),
        ({"R": np.zeros(5)}, r"'R' must be 2-D"),
        ({}, "no channels"),
        ({"R": np.zeros((0, 5))}, "empty image"),
    ],
)
def test_write_rejects_bad_shapes(tmp_path, channels, words):
    with pytest.raises(FrameFileError, match=words) as e:
        write_frame(tmp_path / "s.exr", channels)
    assert "\n" not in str(e.value)
    assert list(tmp_path.iterdir()) == []


def test_missing_and_garbage_files(tmp_path):
    with pytest.raises(FrameFileError, match=r"nope\.exr: no such frame file"):
        read_frame(tmp_path / "nope.exr")
    garbage = tmp_path / "garbage.exr"
    garbage.write_bytes(b"this is not an EXR file\n" * 20)
    with pytest.raises(FrameFileError, match=r"garbage\.exr: not a readable EXR file") as e:
        read_frame(garbage)
    assert "\n" not in str(e.value)
    truncated = tmp_path / "truncated.exr"
    write_frame(tmp_path / "ok.exr", _channels(np.random.default_rng(3)))
    truncated.write_bytes((tmp_path / "ok.exr").read_bytes()[:40])
    with pytest.raises(FrameFileError, match="truncated.exr") as e:
        read_frame(truncated)
    assert "\n" not in str(e.value)


def test_failing_write_leaves_no_file_and_no_temp_file(tmp_path, monkeypatch):
    import OpenEXR

    real = OpenEXR.File

    class Failing:
        def __init__(self, header, channels):
            self._f = real(header, channels)

        def write(self, filename):
            self._f.write(filename)  # a complete temporary file exists now
            raise OSError("disk full (simulated)")

    ch = _channels(np.random.default_rng(4), list(exr.RGB))
    monkeypatch.setattr(OpenEXR, "File", Failing)
    with pytest.raises(OSError, match="simulated"):
        write_frame(tmp_path / "new.exr", ch)
    assert list(tmp_path.iterdir()) == []
    # An existing frame is left as it was.
    monkeypatch.setattr(OpenEXR, "File", real)
    write_frame(tmp_path / "old.exr", ch)
    before = (tmp_path / "old.exr").read_bytes()
    monkeypatch.setattr(OpenEXR, "File", Failing)
    with pytest.raises(OSError):
        write_frame(tmp_path / "old.exr", {k: v + 1 for k, v in ch.items()})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.exr"]
    assert (tmp_path / "old.exr").read_bytes() == before
    # An interrupt (BaseException) cleans up too.
    monkeypatch.setattr(os, "replace", lambda *a: (_ for _ in ()).throw(KeyboardInterrupt()))
    monkeypatch.setattr(OpenEXR, "File", real)
    with pytest.raises(KeyboardInterrupt):
        write_frame(tmp_path / "int.exr", ch)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.exr"]


def test_write_creates_parent_folders(tmp_path):
    write_frame(tmp_path / "a" / "b" / "c.exr", {"R": np.ones((1, 1))})
    assert read_frame(tmp_path / "a" / "b" / "c.exr")["R"][0, 0] == 1.0


# ---- metrics -----------------------------------------------------------------------------------


def test_relmse_formula():
    rng = np.random.default_rng(5)
    ref = rng.uniform(0, 2, (4, 6, 3))
    x = ref + rng.normal(0, 0.1, ref.shape)
    expected = np.mean([(a - b) ** 2 / (b * b + 0.01) for a, b in zip(x.ravel(), ref.ravel())])
    assert relmse(x, ref) == pytest.approx(expected, rel=1e-12)
    assert relmse(ref, ref) == 0.0
    np.testing.assert_allclose(relmse_map(x, ref).mean(), expected, rtol=1e-12)
    assert relmse_map(x, ref).shape == (4, 6)
    with pytest.raises(ValueError, match="shapes differ"):
        relmse(x, ref[:2])


def test_srgb_and_psnr():
    # IEC 61966-2-1 reference points; clamping to [0, 1].
    np.testing.assert_allclose(srgb_encode(np.array([0.0, 0.0031308, 0.18, 0.5, 1.0, 7.0, -1.0])),
                               [0.0, 0.04045, 0.46135, 0.73536, 1.0, 1.0, 0.0], atol=2e-5)
    a = np.full((4, 4, 3), 0.5)
    b = a.copy()
    b[0, 0, 0] = 0.6  # one value off
    e = srgb_encode(b) - srgb_encode(a)
    assert psnr(b, a) == pytest.approx(-10 * np.log10(np.mean(e**2)), rel=1e-12)
    assert psnr(a, a) == 100.0
    assert psnr(a + 5, a + 3) == 100.0  # both clamp to white
    assert to_png_uint8(np.array([0.0, 1.0, 0.5])).tolist() == [0, 255, 188]


def test_flip_is_zero_for_identical_images_and_positive_otherwise():
    from frames.metrics import flip

    rng = np.random.default_rng(6)
    a = rng.uniform(0, 1, (16, 16, 3)).astype(np.float32)
    assert flip(a, a) == pytest.approx(0.0, abs=1e-7)
    assert flip(a * 0.5, a) > 0.01
