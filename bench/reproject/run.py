"""The reprojection benchmark run: checks ``cfg.bench``, builds the scene and model from the command's
config (``rrf.realtime.from_config``), runs the parts it asks for and writes results.json,
results.csv, summary.md, plots/ and glossy/ into the run directory, each file atomically."""
from __future__ import annotations

import math
import os
import time
from pathlib import Path

from bench.reproject.glossy import run_glossy
from bench.reproject.scenarios import run_ablation, run_scenarios
from bench.reproject.timing import run_timing
from frames.atomic import write_atomic, write_json_atomic
from report.provenance import package_versions, resolved_config
from report.tables import write_csv


def check_section(b) -> None:
    """One-line errors for a ``bench`` section that cannot run."""
    for key in ("ns", "ablation_ns"):
        for n in b[key]:
            if int(n) < 2:
                raise ValueError(f"bench.{key}: every n must be >= 2 (at least one B-frame), got {n}")
    if int(b.repeats) < 1:
        raise ValueError(f"bench.repeats must be >= 1, got {b.repeats}")
    if b.variants and not b.timing:
        raise ValueError("bench.variants are measured on the timing case: they need bench.timing=true")
    if int(b.variant_rounds) < 1:
        raise ValueError(f"bench.variant_rounds must be >= 1, got {b.variant_rounds}")
    for k, v in b.speeds.items():
        if not float(v) > 0:
            raise ValueError(f"bench.speeds.{k} must be > 0 px, got {v}")


def jsonable(obj):
    """JSON-safe copy: dict keys as str, NaN as null, infinities as +-1e300."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else (1e300 if obj > 0 else -1e300)
    return obj


def run_parts(cfg, out: Path, scene, model, log) -> tuple[dict, dict]:
    """({part: its rows or record}, {part: seconds}): the scenario cases, the anti-aliased cases, the
    ablation, the glossy limitation and the timing, as ``cfg.bench`` enables them."""
    b = cfg.bench
    parts, timings = {}, {}
    t = time.perf_counter()
    keep_case = (b.ablation_scenario, b.ablation_speed) if b.ablation else None
    parts["rows"], parts["cases"], keep = run_scenarios(cfg, scene, model, log, keep_case=keep_case)
    timings["scenarios_s"] = time.perf_counter() - t
    t = time.perf_counter()
    parts["aa_rows"], parts["aa_cases"] = [], []
    if int(b.aa_supersample) > 1 and list(b.aa_speeds) and list(b.aa_ns):
        amps = {(c["scenario"], c["speed"]): c["amplitude"] for c in parts["cases"]}
        parts["aa_rows"], parts["aa_cases"], _ = run_scenarios(cfg, scene, model, log, supersample=int(b.aa_supersample),
                                                               speeds=list(b.aa_speeds), ns=list(b.aa_ns), amplitudes=amps)
    timings["aa_s"] = time.perf_counter() - t
    t = time.perf_counter()
    parts["ablation"] = run_ablation(cfg, keep) if b.ablation else []
    timings["ablation_s"] = time.perf_counter() - t
    t = time.perf_counter()
    parts["glossy"], parts["glossy_files"] = run_glossy(cfg, out, scene, model, log) if b.glossy else ([], {})
    timings["glossy_s"] = time.perf_counter() - t
    t = time.perf_counter()
    parts["timing"] = run_timing(cfg, scene, model, parts["cases"], log) if b.timing else None
    timings["timing_s"] = time.perf_counter() - t
    return parts, timings


def results(cfg, info: dict, parts: dict, record: dict) -> dict:
    """The results.json record (before files and runtime): run info, every part's rows, summaries, targets."""
    from bench.reproject.report import case_summary, check_targets

    b = cfg.bench
    rows, aa_rows, glossy, timing = parts["rows"], parts["aa_rows"], parts["glossy"], parts["timing"]
    target_speed = "moderate" if "moderate" in b.run_speeds else str(b.run_speeds[0])
    target_n = 4 if 4 in [int(n) for n in b.ns] else int(b.ns[0])
    return {
        "info": info, "target_speed": target_speed, "target_n": target_n,
        "cases": parts["cases"], "rows": rows, "summary": case_summary(rows), "ablation": parts["ablation"], "glossy": glossy,
        "aa_cases": parts["aa_cases"], "aa_rows": aa_rows, "aa_summary": case_summary(aa_rows) if aa_rows else [],
        "glossy_summary": case_summary(glossy) if glossy else [], "timing": timing,
        "targets": check_targets(rows, timing, target_speed, target_n)
        + check_targets(rows, None, target_speed, target_n, label="farther fill ", method="bidirectional_farther")
        + (check_targets(aa_rows, None, target_speed, target_n, label=f"AA x{int(b.aa_supersample)} ") if aa_rows else []),
        **record,
    }


def write_outputs(out: Path, result: dict, md: str) -> None:
    """results.json, results.csv (every table's rows, tagged) and summary.md."""
    timing = result["timing"]
    write_json_atomic(out / "results.json", jsonable(result))
    csv_rows = ([{"table": "main", **r} for r in result["rows"]] + [{"table": "aa", **r} for r in result["aa_rows"]]
                + [{"table": "ablation", **r} for r in result["ablation"]]
                + [{"table": "glossy", **r} for r in result["glossy"]]
                + ([{"table": "timing", **r} for r in timing["bframe_rows"]] if timing else []))
    write_csv(out / "results.csv", csv_rows)
    write_atomic(out / "summary.md", lambda tmp: Path(tmp).write_text(md), suffix=".md")


def run_bench(cfg, out_dir=None, log=print) -> dict:
    """Run everything ``cfg.bench`` asks for and write the outputs into ``out_dir`` (default bench.out_dir)."""
    import jax

    from bench.reproject.plots import make_plots
    from bench.reproject.report import markdown_summary
    from rrf.realtime.from_config import init_backend, load_scene_from_config, obtain_model

    backend = init_backend(cfg).variant
    record = {"config": resolved_config(cfg), "versions": package_versions()}
    t_start = time.perf_counter()
    load_start = os.getloadavg()
    b = cfg.bench
    check_section(b)
    if b.variants:  # their keys and values checked before anything runs
        from bench.reproject.variants import settings

        settings(cfg.reproject, b.variants)
    out = Path(out_dir or b.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scene = load_scene_from_config(cfg.scene)
    model, _, model_dir = obtain_model(cfg, scene)
    log(f"scene {scene.name} {cfg.camera.width}x{cfg.camera.height}, backend {backend}, JAX {jax.default_backend()}, "
        f"model {model_dir} ({model.num_leaves} partitions)")
    parts, timings = run_parts(cfg, out, scene, model, log)
    info = {"scene": scene.name, "width": int(cfg.camera.width), "height": int(cfg.camera.height),
            "backend": backend, "jax_backend": jax.default_backend(), "jax_devices": [str(d) for d in jax.devices()],
            "model_dir": model_dir, "num_partitions": int(model.num_leaves), "num_params": int(model.num_params),
            "repeats": int(b.repeats), "cpu_count": os.cpu_count(), "loadavg_start": list(load_start),
            "loadavg_end": list(os.getloadavg())}
    result = results(cfg, info, parts, record)
    files = {"results.json": str(out / "results.json"), "results.csv": str(out / "results.csv"),
             "summary.md": str(out / "summary.md"), **parts["glossy_files"]}
    if b.plots:
        files.update(make_plots(out / "plots", result))
    timings["total_s"] = time.perf_counter() - t_start
    result["files"], result["runtime"] = files, timings
    md = markdown_summary(result) + f"\nRuntime {timings['total_s']:.0f} s.\n"
    write_outputs(out, result, md)
    log(md)
    log(f"wrote {out} in {timings['total_s']:.0f} s")
    return result
