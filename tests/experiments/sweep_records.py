"""Fixture run records for the gather / analysis tests: the files each command writes, in miniature
(no Mitsuba, no training). ``write_records(root)`` returns the directories it wrote."""
import json
from pathlib import Path


def _json(path: Path, obj) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj))


def _config(hidden, optimizer, max_leaves, scene="cornell_box"):
    return {"scene": {"name": scene, "path": None}, "model": {"hidden": hidden, "grow": []},
            "partition": {"error_threshold": 0.02, "max_leaves": max_leaves}, "train": {"optimizer": optimizer, "iterations": 300},
            "data": {"spp": 32, "train_lights": 12}, "reproject": {"iterations": 3, "init_dual": True},
            "spp": 256, "seed": 0, "n": 2, "hydra": {"ignored": True}}


STAGES = {"gbuffer": 2.0, "direct": 1.0, "traversal": 0.5, "rrf": 0.8, "total": 4.3}

TRAIN = [  # hidden, optimizer, leaves, frame ms, relmse, flip, model bytes, train s
    ([10, 5], "adam", 1, 3.0, 0.30, 0.20, 1000, 2.0),
    ([20, 10], "adam", 4, 4.0, 0.10, 0.12, 9000, 5.0),
    ([40, 20], "lm", 4, 6.0, 0.12, 0.11, 30000, 40.0),  # dominated in relMSE by 20-10
    ([64, 32], "adam", 16, 9.0, 0.05, 0.08, 200000, 20.0),
]


def write_records(root: Path) -> dict:
    root = Path(root)
    sweep = root / "sweep"
    for i, (h, opt, L, ms, rel, flip, nbytes, ts) in enumerate(TRAIN):
        d = sweep / str(i)
        _json(d / "metrics.json", {
            "scene": "cornell_box", "attributes": ["position", "light", "normal"], "num_partitions": L,
            "num_params": nbytes // 4, "model_bytes": nbytes, "hidden": h, "optimizer": opt, "datagen_s": 1.0,
            "train_s": ts, "val_relmse_indirect": rel / 2, "test_relmse_indirect": rel / 2, "samples": {"train": 100, "val": 10},
            "views": {"train": 4}, "spp": 32, "seed": 0, "fit_report": {"rounds": [{}, {}], "passed": False},
            "versions": {"jax": "x"}, "config": _config(h, opt, L)})
        _json(d / "eval_frame.json", {
            "scene": "cornell_box", "eval_width": 64, "eval_height": 64, "reference_spp": 1024, "frame_ms": ms,
            "frame_ms_min": 0.9 * ms, "frame_ms_max": 1.2 * ms, "relmse": rel, "flip": flip, "psnr": 30 - 10 * rel,
            "stages_ms": {s: {"median": v, "min": v, "max": v} for s, v in STAGES.items()}})
        (d / ".hydra").mkdir(parents=True, exist_ok=True)
        (d / ".hydra" / "overrides.yaml").write_text(f"- model.hidden=[{h[0]},{h[1]}]\n- train.optimizer={opt}\n")
    _json(sweep / "_eval" / "path_tracer_cornell_box_abcd_64x64.json", {
        "kind": "path_tracer_ladder", "scene": "cornell_box", "width": 64, "height": 64, "reference_spp": 1024,
        "rows": [{"spp": s, "seconds": {"median": 0.004 * s, "min": 0.003 * s, "max": 0.005 * s},
                  "relmse": 1.2 / s, "flip": 0.5 / s ** 0.5, "psnr": 10 + 3 * s ** 0.5} for s in (1, 2, 4, 8)]})
    # bench_reproject-style record: two runs of a sweep over reproject.iterations
    for j, it in enumerate((1, 3)):
        rows = []
        for n in (2, 4):
            for k in range(1, n):
                for method, psnr, ms in (("bidirectional", 30 + it + k, 2.0 * it), ("reverse", 26, 0.5), ("crossfade", 22, 0.1)):
                    rows.append({"scenario": "both", "speed": "moderate", "n": n, "method": method, "k": k,
                                 "alpha": k / n, "psnr": psnr, "flip": None, "relmse": 0.01, "fail_fraction": 0.001,
                                 "ms": ms, "ms_min": ms, "ms_max": ms})
        cfg = _config([20, 10], "adam", 8)
        cfg["reproject"]["iterations"] = it
        _json(root / "bframes" / str(j) / "results.json", {"info": {"scene": "cornell_box"}, "cases": [], "rows": rows,
                                                             "timing": {"bframe_ms": 2.0, "rrf_iframe_ms": 40.0,
                                                                        "bframe_rows": []}, "config": cfg})
    # bench_scaling-style record
    costs = {"resolution": {"x_name": "pixels", "rows": [], "fits": {}}, "bframes_n": {"x_name": "n", "rows": [], "fits": {}}}
    for x in (4096, 16384, 65536):
        costs["resolution"]["rows"].append({"x": x, "series": "total", "ms": {"median": 1e-3 * x, "min": 1e-3 * x, "max": 1e-3 * x}})
    costs["resolution"]["fits"]["total"] = {"exponent": 1.0, "coef": 1e-3, "r2": 1.0}
    for n in (2, 4, 8):
        costs["bframes_n"]["rows"].append({"x": n, "series": "per_shown_frame", "ms": {"median": 40.0 / n, "min": 35.0 / n, "max": 45.0 / n}})
    costs["bframes_n"]["fits"]["per_shown_frame"] = {"exponent": -1.0, "coef": 40.0, "r2": 1.0}
    _json(root / "scaling" / "results.json", {"kind": "bench_scaling", "info": {"scene": "cornell_box"}, "costs": costs,
                                              "config": {"seed": 0, "scaling": {"ns": [2, 4, 8]}}})
    # bench_rrf-style record
    _json(root / "bench_rrf" / "results.json", {
        "machine": {"cpu_count": 2}, "config": {"seed": 0, "spp": 1024},
        "scenes": {"cornell_glossy": {
            "training": {"default": {"num_partitions": 8, "model_bytes": 40000, "train_s": 30.0, "val_relmse_indirect": 0.02,
                                     "hidden": [20, 10], "optimizer": "adam", "spp": 256, "attributes": ["position"]}},
            "num_partitions": 8, "model_bytes": 40000,
            "stages": {"ms": {s: {"median": 10 * v, "min": 9 * v, "max": 12 * v} for s, v in STAGES.items()},
                       "width": 512, "height": 512, "model_bytes": 40000, "num_partitions": 8, "repeats": 7},
            "equal_quality": {"width": 512, "height": 512, "reference_spp": 1024, "rrf_relmse": 0.2, "rrf_psnr": 20.0,
                              "rrf_total_ms": {"median": 43.0, "min": 40.0, "max": 50.0},
                              "ladder": [{"spp": s, "seconds": {"median": 0.2 * s, "min": 0.2 * s, "max": 0.3 * s},
                                          "relmse": 1.5 / s} for s in (1, 2, 4, 8)]},
            "rates": {"stage": {"grouped": {"gflops": {"median": 2.0}}}}}}})
    # render_rrf and interpolate records
    _json(root / "render" / "f.exr.json", {**STAGES, "stats_ms": {s: {"median": v, "min": v, "max": v} for s, v in STAGES.items()},
                                            "width": 32, "height": 32, "num_lights": 1, "num_partitions": 4,
                                            "config": {"scene": {"name": "cornell_box"}, "seed": 0}})
    _json(root / "interp" / "interpolate.json", {"n": 3, "width": 32, "height": 32, "frames": [
        {"k": 1, "alpha": 1 / 3, "ms": 1.5, "fail_fraction": 0.01}, {"k": 2, "alpha": 2 / 3, "ms": 1.4, "fail_fraction": 0.02}],
        "params": {"iterations": 3, "init_dual": True}})
    return {"sweep": sweep, "root": root}
