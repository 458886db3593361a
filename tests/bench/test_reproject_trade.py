"""The B-frame trade of experiments.gather (bench.reproject.trade): points per (run, n) from bench_reproject
rows, computed by hand on a small table, and the figure and table files."""
import pytest

from bench.reproject.trade import baselines, draw_trade, trade_points, trade_table


def _rows():
    rows = [{"kind": "bframe_timing", "run": "r0", "bframe_ms": 10.0, "rrf_iframe_ms": 40.0, "reference_ms": 900.0,
             "reference_spp": 64, "width": 512},
            {"kind": "bframe_timing", "run": "r1", "bframe_ms": 8.0, "rrf_iframe_ms": 44.0, "reference_ms": 1100.0,
             "reference_spp": 64, "width": 512}]
    for run, near in (("r0", 0), ("r1", 2)):
        for n in (2, 4):
            for k in range(1, n):
                rows.append({"kind": "bframe", "run": run, "scene": "cornell_box", "method": "bidirectional", "n": n,
                             "k": k, "relmse": 0.01 * k, "psnr": 30.0 + k, "psnr_inner": 44.0 + k,
                             "reproject.iterations": 3, "reproject.nearest_iterations": near})
            rows.append({"kind": "bframe", "run": run, "method": "reverse", "n": n, "k": 1, "relmse": 9.0})
    rows.append({"kind": "bframe", "run": "untimed", "method": "bidirectional", "n": 2, "k": 1, "relmse": 1.0})
    return rows


def test_points_by_hand():
    pts = {(p["run"], p["n"]): p for p in trade_points(_rows())}
    assert set(pts) == {("r0", 2), ("r0", 4), ("r1", 2), ("r1", 4)}  # baselines and untimed runs left out
    p = pts[("r0", 4)]
    assert p["frame_ms"] == pytest.approx((40.0 + 3 * 10.0) / 4)
    assert p["frame_vs_rrf"] == pytest.approx((40.0 + 3 * 10.0) / 4 / 40.0) and p["path_vs_rrf"] == pytest.approx(900.0 / 40.0)
    assert p["relmse"] == pytest.approx(3 / 4 * 0.02)  # mean of 0.01, 0.02, 0.03 over the B-frames, I-frames exact
    assert p["psnr"] == pytest.approx(32.0) and p["psnr_inner"] == pytest.approx(46.0)
    assert pts[("r1", 2)]["frame_ms"] == pytest.approx((44.0 + 8.0) / 2)
    assert pts[("r1", 2)]["label"] == "m=3 near=2"
    assert baselines(_rows()) == {"rrf_ms": 42.0, "path_ms": 1000.0, "path_spp": 64.0}


def test_figure_and_table(tmp_path):
    files = draw_trade(_rows(), tmp_path)
    assert (tmp_path / "bframe_trade_cornell_box.png").stat().st_size > 1000
    text = (tmp_path / "bframe_trade_cornell_box.md").read_text()
    assert text == trade_table(_rows()) + "\n"
    assert "RRF every frame" in text and "path tracing 64 spp" in text and set(files) == {"bframe_trade_cornell_box"}
    assert draw_trade([r for r in _rows() if r["kind"] != "bframe_timing"], tmp_path / "none") == {}


def test_timing_rows_without_a_path_traced_frame(tmp_path):
    rows = [{k: v for k, v in r.items() if k not in ("reference_ms", "reference_spp", "width")} for r in _rows()]
    assert "path tracing" not in trade_table(rows) and "RRF every frame" in trade_table(rows)
    assert set(draw_trade(rows, tmp_path)) == {"bframe_trade_cornell_box"}


def test_one_figure_per_scene(tmp_path):
    other = [dict(r, run="o" + r["run"], scene="room") if r.get("scene") else dict(r, run="o" + r["run"]) for r in _rows()]
    files = draw_trade(_rows() + other, tmp_path)
    assert set(files) == {"bframe_trade_cornell_box", "bframe_trade_room"}
    assert "n" in (tmp_path / "bframe_trade_room.md").read_text()
