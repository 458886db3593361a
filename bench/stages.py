"""The paper's stage table for the built-in scenes, the library body of ``python -m experiments.bench_stages``.

Per scene of ``bench.scenes``, then of ``bench.xml_scenes`` (Mitsuba XML files with their boxes
sidecars, rows named by their file stems, ``scene.movable`` declared on them), its trained model (the
model cache, trained now when missing) at the scene's budget (``bench.budgets``: ``default`` = the
run's own training sections, another name merges ``bench.budget_sections.<name>``, as in bench_rrf),
then every scene's frame at ``camera.width x camera.height`` in motion (``bench.scaling``'s frame
tasks: camera, light and movable object move every round, so every timed frame has new hit pixels)
in interleaved rounds over all scenes, so one run's load falls on every scene alike:
``render.repeats`` rounds after a warm-up, median with min and max per stage (G-buffer, direct, traversal, rrf, total ms), fps = 1000 / total, model MB (10^6 bytes),
leaves, and each scene's frame time over the reference scene's. The paper's rows (an NVIDIA GPU of
2013) are printed beside them. Writes ``results.json`` and ``stages.md`` into the run directory.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from frames.atomic import write_atomic, write_json_atomic
from report.provenance import machine, package_versions, resolved_config
from report.summary import summarize
from report.tables import markdown_table, sig
from report.timing import interleaved

#: The paper's results table (Ren et al. 2013, a GPU of 2013): model MB, fps, direct / traversal / RRF ms.
PAPER_ROWS = {"CornellBox": (5.64, 61.9, 5.33, 2.39, 8.43), "Plant": (66.77, 32.6, 5.10, 2.52, 23.05),
              "Kitchen": (33.12, 36.5, 15.34, 2.37, 9.62), "Sponza": (24.81, 60.8, 6.75, 2.16, 7.54),
              "Bedroom": (109.09, 69.1, 2.61, 2.44, 9.40)}
STAGES = ("gbuffer", "direct", "traversal", "rrf", "total")


def scene_budget(b, name: str) -> str:
    """The training budget of scene ``name``: bench.budgets[name], else default."""
    return str((b.get("budgets") or {}).get(name, "default"))


def xml_entries(b, scene_movable) -> list[dict]:
    """The ``bench.xml_scenes`` entries (bench.rrf_run.xml_entry: path and sidecar boxes), each with
    the command line's ``scene.movable`` declared and its file stem as its row's name."""
    from bench.rrf_run import with_movable, xml_entry

    return [{**with_movable(xml_entry(p), scene_movable, None), "row": Path(p).stem} for p in (b.get("xml_scenes") or [])]


def check_section(b, xml_rows=()) -> None:
    """One-line errors for a ``bench`` section that cannot run, before any model is trained
    (``xml_rows``: the row names of its XML scenes, their file stems)."""
    from rrf.scene.library import BUILTIN_SCENES, COMPLEX_SCENES

    known = BUILTIN_SCENES + COMPLEX_SCENES
    scenes = list(b.scenes)
    bad = [s for s in scenes if s not in known]
    if not scenes or bad:
        raise ValueError(f"bench.scenes: unknown or no scene(s) {bad}; choose from {', '.join(known)}")
    if b.reference_scene not in scenes:
        raise ValueError(f"bench.reference_scene {b.reference_scene!r} must be one of bench.scenes {scenes}")
    clash = [r for r in xml_rows if r in scenes or list(xml_rows).count(r) > 1]
    if clash:
        raise ValueError(f"bench.xml_scenes: file stems {sorted(set(clash))} repeat a scene's name; rename the files")
    sections = b.get("budget_sections") or {}
    for name in [*scenes, *xml_rows]:
        budget = scene_budget(b, name)
        if budget != "default" and budget not in sections:
            raise ValueError(f"bench.budgets.{name}: unknown budget {budget!r}; choose from default, {', '.join(sections)}")


def stage_rows(results: dict, models: dict, reference: str) -> list[dict]:
    """Per scene: the stage summaries (ms) of its timed frames, fps, model MB, leaves and its total
    over the reference scene's (medians)."""
    ref = float(np.median([t["total"] for t in results[reference]]))
    rows = []
    for name, times in results.items():
        ms = {s: summarize([t[s] for t in times]) for s in STAGES}
        m = models[name]
        rows.append({"scene": name, "ms": ms, "fps": 1e3 / ms["total"]["median"], "model_mb": m["model_bytes"] / 1e6,
                     "leaves": m["num_partitions"], "budget": m["budget"], "over_reference": ms["total"]["median"] / ref,
                     "training": m["training"]})
    return rows


def format_table(rows: list[dict], width: int, height: int, reference: str) -> str:
    """The measured rows and the paper's in one Markdown table (the one table writer)."""
    head = ["scene", "training", "G-buffer ms", "direct ms", "traversal ms", "RRF ms", "total ms", "fps",
            "model MB", "leaves", f"total / {reference}'s"]
    body = []
    for r in rows:
        ms = r["ms"]
        body.append([r["scene"], r["budget"], *(sig(ms[s]["median"], 3) for s in STAGES), sig(r["fps"], 3),
                     sig(r["model_mb"], 3), r["leaves"], f"{r['over_reference']:.2f}x"])
    for name, (mb, fps, d, t, e) in PAPER_ROWS.items():
        body.append([f"paper: {name}", "paper", "-", sig(d, 3), sig(t, 3), sig(e, 3), sig(1e3 / fps, 3), sig(fps, 3),
                     sig(mb, 4), "-", "-"])
    return f"{width}x{height}, frames in motion, median of the timed rounds\n\n" + markdown_table(head, body)


def training_record(metrics: dict, loaded: bool) -> dict:
    """What the table states of a model's training: its data, fit and error (metrics.json)."""
    keys = ("num_partitions", "model_bytes", "datagen_wall_s", "train_s", "val_relmse_indirect",
            "test_relmse_indirect", "spp", "hidden", "views", "samples", "leaves_stopped_by")
    return {**{k: metrics.get(k) for k in keys}, "loaded_from_cache": bool(loaded)}


def _scene_and_model(cfg, entry: dict, log) -> tuple:
    """(scene, model, record) of one scene entry (``{"name": built-in}`` or an ``xml_entries`` one)
    at its budget (bench.rrf_run.budget_config and obtain)."""
    from bench.rrf_run import budget_config, entry_scene, obtain

    scene = entry_scene(entry)
    row = entry.get("row", entry["name"])
    budget = scene_budget(cfg.bench, row)
    t0 = time.perf_counter()
    cfg_b = budget_config(cfg, entry["name"], budget, entry)
    if entry["name"] != "xml":
        cfg_b.scene.movable = []  # the command line's scene.movable is the XML scenes' declaration
    model, metrics, run_dir, loaded = obtain(cfg_b, scene)
    log(f"[{row}] model ({budget}): {model.num_leaves} leaves, {model.model_bytes / 1e6:.3f} MB, "
        f"{'from the cache' if loaded else 'trained'} in {time.perf_counter() - t0:.1f} s ({run_dir})")
    rec = {"budget": budget, "run_dir": run_dir, "num_partitions": int(model.num_leaves),
           "model_bytes": int(model.model_bytes), "training": training_record(metrics, loaded)}
    return scene, model, rec


def run_stages(cfg, run_dir: str) -> dict:
    """Every scene's model, then their frames in interleaved rounds; writes results.json and stages.md
    into ``run_dir`` and prints the table (module doc)."""
    from omegaconf import OmegaConf

    from bench.rrf import default_camera
    from bench.scaling import frame_tasks
    from rrf.realtime.from_config import init_backend

    b = cfg.bench
    xml = xml_entries(b, cfg.scene.get("movable"))
    check_section(b, [e["row"] for e in xml])
    backend = init_backend(cfg).variant
    repeats = int(cfg.render.repeats)
    if repeats < 1:
        raise ValueError(f"render.repeats must be >= 1, got {repeats}")
    t_start = time.perf_counter()

    def log(msg):
        print(f"[stages {time.perf_counter() - t_start:6.1f} s] {msg}", flush=True)

    out = Path(run_dir)
    res = {"kind": "bench_stages", "machine": machine(), "backend": backend, "config": resolved_config(cfg),
           "versions": package_versions()}
    W, H = int(cfg.camera.width), int(cfg.camera.height)
    tasks, models = {}, {}
    for entry in [{"name": s} for s in b.scenes] + xml:
        name = entry.get("row", entry["name"])
        scene, model, models[name] = _scene_and_model(cfg, entry, log)
        light = np.asarray(scene.defaults.light, np.float64)[None]
        tasks.update(frame_tasks(scene, {name: (model, default_camera(scene, W, H), light)}, repeats))
    log(f"timing {len(tasks)} scenes at {W}x{H}: a warm-up, then {repeats} interleaved rounds")
    rows = stage_rows(interleaved(tasks, repeats), models, str(b.reference_scene))
    for r in rows:
        r["meets_ratio"] = bool(r["over_reference"] <= float(b.target_ratio))
        r["meets_model_mb"] = bool(r["model_mb"] <= float(b.target_model_mb))
    res.update(width=W, height=H, repeats=repeats, rows=rows, paper=PAPER_ROWS,
               targets={"ratio": float(b.target_ratio), "model_mb": float(b.target_model_mb)})
    res["machine"]["loadavg_end"] = list(os.getloadavg())
    res["runtime_s"] = time.perf_counter() - t_start
    table = format_table(rows, W, H, str(b.reference_scene))
    # written at the end: a scene refused on the way (bad input, a run over the caps) leaves no run files
    write_atomic(out / "config.yaml", lambda tmp: OmegaConf.save(cfg, tmp, resolve=True))
    write_json_atomic(out / "results.json", res)
    write_atomic(out / "stages.md", lambda tmp: Path(tmp).write_text(table + "\n"))
    print(table)
    log(f"wrote {out / 'results.json'}")
    return res
