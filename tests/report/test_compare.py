"""A frame against its reference (report/compare.py, report/side_by_side.py): the numbers are
frames.metrics' on the same arrays, bad pairs are refused naming the file at fault, and the picture
holds the two tone-mapped frames pixel for pixel and the error map on its stated scale."""
from __future__ import annotations

import json

import imageio.v3 as iio
import numpy as np
import pytest

from frames.exr import DIRECT, INDIRECT, RGB, unstack
from frames.metrics import flip, psnr, relmse, relmse_map, to_png_uint8
from report.compare import CompareError, compare_frames, format_table, group_pairs
from report.side_by_side import ERROR_COLORMAP, ERROR_RANGE, layout, save_comparison, save_side_by_side

H, W = 12, 20


def _frame(rng, scale=1.0, groups=("full", "direct", "indirect")) -> dict:
    d = scale * rng.random((H, W, 3)).astype(np.float32)
    i = 0.3 * scale * rng.random((H, W, 3)).astype(np.float32)
    ch = {"Z": np.ones((H, W), np.float32)}
    if "full" in groups:
        ch.update(unstack(RGB, d + i))
    if "direct" in groups:
        ch.update(unstack(DIRECT, d))
    if "indirect" in groups:
        ch.update(unstack(INDIRECT, i))
    return ch


@pytest.fixture
def pair():
    return _frame(np.random.default_rng(1)), _frame(np.random.default_rng(2))


def test_numbers_are_frames_metrics_on_the_arrays(pair):
    a, ref = pair
    rec = compare_frames(a, ref)
    assert (rec["width"], rec["height"], rec["absent"]) == (W, H, [])
    for group, names in (("full", RGB), ("direct", DIRECT), ("indirect", INDIRECT)):
        x = np.stack([a[n] for n in names], -1)
        r = np.stack([ref[n] for n in names], -1)
        m = rec["groups"][group]
        assert m["relmse"] == relmse(x, r) and m["psnr"] == psnr(x, r) and m["flip"] == flip(x, r)
        assert m["relmse"] == pytest.approx(float(np.mean((x.astype(np.float64) - r) ** 2 / (r.astype(np.float64) ** 2 + 0.01))))
    assert list(rec["groups"]) == ["full", "direct", "indirect"]


def test_identical_frames_give_zero_error_and_the_psnr_cap(pair):
    a, _ = pair
    rec = compare_frames(a, {k: v.copy() for k, v in a.items()})
    for m in rec["groups"].values():
        assert m == {"relmse": 0.0, "psnr": 100.0, "flip": 0.0}


def test_groups_in_neither_frame_are_listed_not_compared():
    rng = np.random.default_rng(3)
    rec = compare_frames(_frame(rng, groups=("full",)), _frame(rng, groups=("full",)))
    assert list(rec["groups"]) == ["full"] and rec["absent"] == ["direct", "indirect"]
    assert "not in either frame: direct, indirect" in format_table(rec)


@pytest.mark.parametrize("lacking", ["A.exr", "REF.exr"])
def test_a_group_in_one_frame_only_is_refused_naming_the_frame_that_lacks_it(pair, lacking):
    a, ref = pair
    short = a if lacking == "A.exr" else ref
    for n in INDIRECT:
        del short[n]
    holding = "REF.exr" if lacking == "A.exr" else "A.exr"
    with pytest.raises(CompareError, match=f"'indirect' .* is in {holding} but missing from {lacking}"):
        group_pairs(a, ref, "A.exr", "REF.exr")


def test_an_incomplete_group_a_size_mismatch_and_nan_are_refused(pair):
    a, ref = pair
    b = dict(a)
    del b["direct.G"]
    with pytest.raises(CompareError, match="A: channel group 'direct' is incomplete: missing direct.G"):
        group_pairs(b, ref)
    small = {k: v[:-2] for k, v in ref.items()}
    with pytest.raises(CompareError, match=f"frame sizes differ: A is {W}x{H}, REF is {W}x{H - 2}"):
        group_pairs(a, small)
    bad = dict(ref)
    bad["indirect.B"] = bad["indirect.B"].copy()
    bad["indirect.B"][1, 1] = np.nan
    with pytest.raises(CompareError, match="REF: channel group 'indirect' holds NaN"):
        group_pairs(a, bad)
    with pytest.raises(CompareError, match="no R, G, B"):
        group_pairs({"Z": a["Z"]}, {"Z": a["Z"]})


def test_a_black_reference_group_has_no_flip(pair):
    a, ref = pair
    for n in DIRECT:
        ref[n] = np.zeros_like(ref[n])
    rec = compare_frames(a, ref)
    assert rec["groups"]["direct"]["flip"] is None and rec["groups"]["full"]["flip"] is not None
    table = format_table(rec)
    assert "FLIP -: the reference's group is black" in table
    assert table.splitlines()[2].split()[0] == "direct" and table.splitlines()[2].split()[-1] == "-"


def test_the_picture_holds_both_frames_and_the_error_map_on_its_scale(tmp_path):
    from matplotlib import colormaps

    rng = np.random.default_rng(4)
    ref = rng.random((H, W, 3)).astype(np.float32) + 0.1
    x = ref.copy()
    x[0, 0] = ref[0, 0] + 50.0  # relMSE far above the scale's top
    info = save_side_by_side(tmp_path / "p.png", x, ref, ("A: x.exr", "REF: r.exr"))
    lay = layout(H, W)
    img = iio.imread(tmp_path / "p.png")[..., :3]
    assert img.shape == (lay.height, lay.width, 3) == (info["height"], info["width"], 3)
    assert lay.scale * H >= 256 and info["error_map"]["range"] == list(ERROR_RANGE)
    ph, pw = lay.panel
    panels = [img[y:y + ph, x0:x0 + pw] for x0, y in lay.origins]
    big = lambda a: np.repeat(np.repeat(a, lay.scale, 0), lay.scale, 1)  # noqa: E731
    np.testing.assert_array_equal(panels[0], big(to_png_uint8(x)))
    np.testing.assert_array_equal(panels[1], big(to_png_uint8(ref)))
    cmap = colormaps[ERROR_COLORMAP]
    top, bottom = (np.round(np.array(cmap(v)[:3]) * 255) for v in (1.0, 0.0))
    s = lay.scale
    assert np.abs(panels[2][s // 2, s // 2].astype(int) - top).max() <= 1  # the huge error: top colour
    assert np.abs(panels[2][-1, -1].astype(int) - bottom).max() <= 1  # no error: bottom colour
    err = relmse_map(x, ref)
    assert err[-1, -1] == 0.0 and err[0, 0] > ERROR_RANGE[1]


def test_picture_and_json_together_or_not_at_all(tmp_path, monkeypatch, pair):
    a, ref = pair
    rec = {"a": "a.exr", "ref": "ref.exr", **compare_frames(a, ref)}
    x, r = (np.stack([c[n] for n in RGB], -1) for c in pair)
    out = save_comparison(tmp_path / "cmp.png", x, r, rec)
    on_disk = json.loads((tmp_path / "cmp.png.json").read_text())
    assert on_disk == json.loads(json.dumps(out)) and on_disk["groups"] == rec["groups"]
    assert on_disk["picture"]["panels"] == ["A: a.exr", "REF: ref.exr", "error map"]

    import frames.atomic

    def broken(path, obj):
        raise OSError("disk full")

    monkeypatch.setattr(frames.atomic, "write_json_atomic", broken)
    with pytest.raises(OSError):
        save_comparison(tmp_path / "again.png", x, r, rec)
    assert not (tmp_path / "again.png").exists() and not (tmp_path / "again.png.json").exists()
