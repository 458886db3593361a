"""Preview PNGs (frames/preview.py): the tone map against the sRGB curve by hand, atomic writes, and
previews that leave nothing behind when one of several fails; FLIP's refusal of a black reference."""
from __future__ import annotations

import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pytest

from frames.metrics import FLIP_MIN_LUMINANCE, flip, to_png_uint8
from frames.preview import preview_path, write_png, write_preview, write_previews


def _srgb_by_hand(v: float) -> int:
    """IEC 61966-2-1 encoding of one clamped linear value, 8 bits, rounded."""
    c = min(max(v, 0.0), 1.0)
    s = 12.92 * c if c <= 0.0031308 else 1.055 * c ** (1 / 2.4) - 0.055
    return int(np.floor(s * 255 + 0.5))


def test_preview_beside_the_frame_file_is_the_tone_mapped_radiance(tmp_path):
    values = np.array([0.0, 0.002, 0.0031308, 0.18, 0.5, 1.0, 7.5, -0.3], np.float32)
    rgb = np.stack([values.reshape(2, 4), values[::-1].reshape(2, 4), np.full((2, 4), 0.25, np.float32)], -1)
    exr_path = tmp_path / "sub" / "frame.exr"
    png = write_preview(exr_path, rgb)
    assert png == tmp_path / "sub" / "frame.png" == preview_path(exr_path)
    img = iio.imread(png)
    assert img.shape == (2, 4, 3) and img.dtype == np.uint8
    expect = np.vectorize(_srgb_by_hand)(rgb.astype(np.float64))
    np.testing.assert_array_equal(img, expect)
    np.testing.assert_array_equal(img, to_png_uint8(rgb))
    assert sorted(p.name for p in png.parent.iterdir()) == ["frame.png"]  # no temporary file left


def test_preview_path_keeps_the_folder_and_stem():
    assert preview_path("runs/a.b/frame_0001.exr").as_posix() == "runs/a.b/frame_0001.png"


@pytest.mark.parametrize("img", [np.zeros((4, 4, 3), np.float32), np.zeros((4, 4, 2), np.uint8), np.zeros(4, np.uint8)])
def test_write_png_refuses_what_is_not_an_8_bit_image(tmp_path, img):
    with pytest.raises(ValueError, match="uint8"):
        write_png(tmp_path / "x.png", img)
    assert list(tmp_path.iterdir()) == []


def test_previews_are_all_written_or_none(tmp_path):
    good = np.full((3, 3, 3), 0.5, np.float32)
    paths = [tmp_path / "b_1.exr", tmp_path / "b_2.exr", tmp_path / "b_3.exr"]
    written = write_previews(paths[:2], [good, good])
    assert [p.name for p in written] == ["b_1.png", "b_2.png"]
    for p in written:
        p.unlink()

    def images():
        yield good
        yield good
        raise OSError("disk full")  # the third frame cannot be read

    with pytest.raises(OSError, match="disk full"):
        write_previews(paths, images())
    assert list(tmp_path.iterdir()) == []


def test_report_figures_save_png_is_the_same_writer(tmp_path):
    from report.figures import save_png

    img = to_png_uint8(np.linspace(0, 1, 24, dtype=np.float32).reshape(2, 4, 3))
    assert save_png(tmp_path / "a.png", img) == str(tmp_path / "a.png")
    np.testing.assert_array_equal(iio.imread(tmp_path / "a.png"), img)


def test_flip_refuses_a_black_reference_with_an_error_not_an_exit():
    x = np.full((8, 8, 3), 0.5, np.float32)
    black = np.zeros_like(x)
    with pytest.raises(ValueError, match="black"):
        flip(x, black)
    dim = np.zeros_like(x)
    dim[2, 2] = 2 * FLIP_MIN_LUMINANCE  # just above the floor: flip-evaluator computes it
    assert 0.0 < flip(x, dim) <= 1.0


def test_flip_evaluator_itself_ends_the_process_on_a_black_reference():
    """Why ``flip`` checks first: flip-evaluator prints a line and exits the interpreter."""
    code = ("import numpy as np, flip_evaluator as f; z = np.zeros((8, 8, 3), np.float32);"
            "f.evaluate(z, z + 0.5, 'HDR'); print('survived')")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert "survived" not in r.stdout and r.returncode != 0
