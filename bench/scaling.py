"""How each cost scales, the library body of ``python -m experiments.bench_scaling [preset=debug]
[scaling.resolutions=[64,128]] ...``.

Five sweeps, each a log-log fit ``ms ~ c x^p`` per series (the exponent p is the scaling):
- ``resolution``: an RRF frame (``rrf.realtime.renderer.render_frame``: G-buffer, direct, traversal, rrf, total)
  at ``scaling.resolutions`` (square, pixels on the x axis);
- ``partitions``: the same frame at ``scaling.size`` with RRFs of ``scaling.partitions`` leaves (x: leaves;
  series traversal, rrf, total);
- ``lights``: the frame with K point lights (x: K; direct is K shadow-ray passes, rrf sums K
  evaluations by linearity);
- ``leaves``: the adaptive fit's time per leaf-round and memory, and the frame's traversal and rrf
  stages in motion with no recompiles, up to thousands of leaves (``bench.scaling_leaves``);
- ``triangles``: the frame's stages at ``scaling.size`` against the scene's triangle count (a room
  around one sphere of ``scaling.triangle_counts`` triangles; ``bench.scaling_triangles``);
- ``bframes_n``: B-frames between one I-frame pair at ``scaling.bframe_size`` for n intervals (x: n):
  ``per_bframe`` (one B-frame), ``all_bframes`` (the n - 1 B-frames), and ``per_shown_frame`` =
  (one RRF I-frame + the n - 1 B-frames) / n, the cost per displayed frame of an I-frame every n frames.

The RRFs are synthetic: a uniform kd-tree (2^d leaves, so partition counts are powers of two) over
the scene's bounding box, random networks of ``scaling.hidden`` on ``scaling.attributes``. Frame cost
depends on a model only through its size and how the pixels fall into its leaves, not on its
training. B-frames use the procedural two-layer scene of ``reproject.synthetic`` (exact flows; the
search runs a fixed number of iterations, so its cost does not depend on the content).

RRF frames are timed in motion (``frame_tasks``): each round renders a new state of a moving camera,
light and object, so the numbers include whatever a frame of new content costs (with the renderer's
static shapes: no recompiles). Every point: one warm-up (compiles), then ``render.repeats`` rounds
(``scaling.bframe_repeats`` for B-frames) in which every point of the sweep runs once, in an order
rotated each round, so slow drifts of the machine's load fall on all points alike; median, min and
max per point. Writes ``results.json`` (rows, fits, machine, resolved config, package versions) and
``scaling.png`` into the run directory (``runs/bench_scaling/<time>``) and prints a table with the
exponents. ``python -m experiments.gather DIR`` adds its rows to a results table.
"""
from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from bench.reproject.evaluation import search_params
from bench.rrf import default_camera
from bench.scaling_leaves import FrameTools, sweep_leaves
from bench.scaling_triangles import sweep_triangles
from frames.atomic import write_atomic, write_json_atomic
from report.provenance import machine, package_versions, resolved_config
from report.summary import loglog_fit, summarize
from report.tables import markdown_table
from report.timing import interleaved

COSTS = ("resolution", "partitions", "lights", "bframes_n", "leaves", "triangles")


def synthetic_model(lo, hi, num_leaves: int, hidden, attributes, seed: int = 0):
    """An RRFModel with a uniform kd-tree of ``num_leaves`` (a power of two) leaves over [lo, hi] and
    random networks: the size and leaf layout of a trained model, none of its accuracy."""
    import jax

    from rrf.model import ensemble, features, mlp, normalize, partition

    L = int(num_leaves)
    depth = L.bit_length() - 1
    if L < 1 or (1 << depth) != L:
        raise ValueError(f"scaling.partitions must be powers of two (uniform kd-trees), got {num_leaves}")
    att = features.as_attributes(attributes)
    D = features.total_width(att)
    tree = partition.uniform_tree(lo, hi, depth)
    params = mlp.init_stacked(jax.random.split(jax.random.PRNGKey(seed), L), D, tuple(int(h) for h in hidden))
    params = jax.tree_util.tree_map(np.asarray, params)
    llo, lhi = tree.leaf_boxes()
    c = np.zeros((L, D), np.float32)
    s = np.ones((L, D), np.float32)
    cc, ss = normalize.box_affine(llo, lhi, 1e-3)
    c[:, :3], s[:, :3] = cc, ss
    rng = np.random.default_rng(seed)
    om = rng.uniform(0.0, 0.2, (L, 3)).astype(np.float32)
    os_ = np.full(L, 0.05, np.float32)
    return ensemble.RRFModel(tree, params, c, s, om, os_, att, tuple(int(h) for h in hidden), normalize.DEFAULT_CLIP)


def frame_tasks(scene, points, repeats: int) -> dict:
    """{key: run(r) -> stage ms dict} rendering one frame per call (rrf.realtime.renderer.render_frame) in
    motion: round r (-1 = the warm-up) shows time u = (r + 1) / repeats of ``motion.default_motion``
    (sweeps ``renderer.MOTION_SWEEPS``) at the point's frame size: the camera slides, the movable
    object moves and the point's lights shift with the motion's light, so every timed frame has
    new hit pixels (no repeats of one warmed view). The scene is put back after each frame."""
    from rrf.realtime.renderer import MOTION_SWEEPS, render_frame
    from rrf.scene.motion import State, apply_state, default_motion, object_pivot, state_at

    rest = State(None, np.array(scene.light_position, np.float64), {})  # the objects at rest, the light where it was

    def task(model, cam, lights):
        motion = dataclasses.replace(default_motion(scene, cam.width, cam.height, *MOTION_SWEEPS), fov=cam.fov)
        pivot = object_pivot(scene, motion.object_id)
        l0 = np.asarray(motion.light[0], np.float64)

        def run(r):
            st = state_at(motion, (r + 1) / max(1, int(repeats)), pivot)
            apply_state(scene, st)
            try:
                return render_frame(scene, model, st.camera, np.asarray(lights) + (st.light - l0)).times_ms
            finally:
                apply_state(scene, rest)

        return run

    return {k: task(*v) for k, v in points.items()}


def frame_rows(results: dict, extras: dict, series) -> list[dict]:
    """Rows {series, ms: {median, min, max}, **extra} from interleaved stage times."""
    return [dict(extras[k], series=s, ms=summarize([t[s] for t in times])) for k, times in results.items() for s in series]


def _frame_sweep(scene, points: dict, extras: dict, series, repeats: int, log, log_series: str, label) -> list[dict]:
    """Interleaved rounds of one frame per point (``points``: key -> (model, camera, lights)); rows of
    the ``series`` stages with ``extras[key]``; logs ``label(row)`` for each ``log_series`` row."""
    rows = frame_rows(interleaved(frame_tasks(scene, points, repeats), repeats), extras, series)
    for r in rows:
        if r["series"] == log_series:
            log(label(r))
    return rows


def fits(rows: list[dict]) -> dict:
    """Per series, the log-log fit ms ~ c x^p of the median ms (``report.summary.loglog_fit``)."""
    out = {}
    for s in dict.fromkeys(r["series"] for r in rows):
        sel = [r for r in rows if r["series"] == s]
        out[s] = loglog_fit([r["x"] for r in sel], [r["ms"]["median"] for r in sel])
    return out


def sweep_resolution(scene, sc, repeats, log) -> list[dict]:
    model = synthetic_model(*scene.bbox, int(sc.leaves), sc.hidden, sc.attributes)
    light = np.asarray(scene.defaults.light, np.float64)[None]
    points = {int(w): (model, default_camera(scene, int(w), int(w)), light) for w in sc.resolutions}
    extras = {w: {"x": w * w, "width": w, "height": w, "num_partitions": model.num_leaves} for w in points}
    return _frame_sweep(scene, points, extras, ("gbuffer", "direct", "traversal", "rrf", "total"), repeats, log, "total",
                        lambda r: f"resolution {r['width']}x{r['height']}: total {r['ms']['median']:.1f} ms")


def sweep_partitions(scene, sc, repeats, log) -> list[dict]:
    cam = default_camera(scene, int(sc.size), int(sc.size))
    light = np.asarray(scene.defaults.light, np.float64)[None]
    models = {int(L): synthetic_model(*scene.bbox, int(L), sc.hidden, sc.attributes, seed=int(L)) for L in sc.partitions}
    extras = {L: {"x": L, "num_partitions": L, "width": int(sc.size), "height": int(sc.size),
                  "model_bytes": int(m.model_bytes)} for L, m in models.items()}
    return _frame_sweep(scene, {L: (m, cam, light) for L, m in models.items()}, extras, ("traversal", "rrf", "total"),
                        repeats, log, "rrf", lambda r: f"partitions {r['x']}: rrf {r['ms']['median']:.1f} ms")


def sweep_lights(scene, sc, repeats, seed, log) -> list[dict]:
    cam = default_camera(scene, int(sc.size), int(sc.size))
    model = synthetic_model(*scene.bbox, int(sc.leaves), sc.hidden, sc.attributes)
    if "light" not in [n for n, _ in model.attributes]:
        raise ValueError("scaling.attributes must include light for the lights sweep")
    lo, hi = np.asarray(scene.light_box, np.float64)
    rng = np.random.default_rng(seed)
    points = {int(K): (model, cam, lo + (hi - lo) * rng.uniform(0.2, 0.8, (int(K), 3))) for K in sc.lights}
    extras = {K: {"x": K, "num_lights": K, "width": int(sc.size), "height": int(sc.size)} for K in points}
    return _frame_sweep(scene, points, extras, ("direct", "rrf", "total"), repeats, log, "total",
                        lambda r: f"lights {r['x']}: total {r['ms']['median']:.1f} ms")


def sweep_bframes(scene, sc, reproject_cfg, repeats, log) -> list[dict]:
    from reproject.interpolate import interpolate
    from reproject.synthetic import demo_scene

    S = int(sc.bframe_size)
    prev, nxt = demo_scene(S, S).frames()
    params, fallback = search_params(reproject_cfg)
    model = synthetic_model(*scene.bbox, int(sc.leaves), sc.hidden, sc.attributes)
    cam = default_camera(scene, S, S)
    light = np.asarray(scene.defaults.light, np.float64)[None]

    def bframes(n):
        def run(r):
            t0 = time.perf_counter()
            fr = interpolate(prev, nxt, n, params, fallback=fallback, warmup=False)
            return {"wall": 1e3 * (time.perf_counter() - t0), "all": sum(f.ms for f in fr),
                    "per": float(np.median([f.ms for f in fr]))}
        return run

    rounds = max(int(sc.bframe_repeats), repeats)
    iframe = frame_tasks(scene, {"iframe": (model, cam, light)}, rounds)["iframe"]  # I-frames in motion
    tasks = {"iframe": lambda r: iframe(r)["total"]}
    tasks.update({int(n): bframes(int(n)) for n in sc.ns})
    res = interleaved(tasks, rounds)
    i_ms = float(np.median(res.pop("iframe")))
    rows = []
    for n, runs in res.items():
        per = [t["per"] for t in runs]
        tot = [t["all"] for t in runs]
        shown = [(i_ms + t) / n for t in tot]
        base = {"x": n, "n": n, "width": S, "height": S, "iframe_ms": i_ms}
        rows += [dict(base, series="per_bframe", ms=summarize(per)), dict(base, series="all_bframes", ms=summarize(tot)),
                 dict(base, series="per_shown_frame", ms=summarize(shown)),
                 dict(base, series="interpolate_wall", ms=summarize([t["wall"] for t in runs]))]
        log(f"n={n}: {np.median(per):.2f} ms per B-frame, {np.median(shown):.2f} ms per shown frame (I-frame {i_ms:.1f} ms)")
    return rows


X_NAMES = {"resolution": "pixels", "partitions": "partitions (leaves)", "lights": "point lights",
           "bframes_n": "n (frame intervals per I-frame pair)", "leaves": "leaves", "triangles": "triangles"}


def check_section(sc, repeats: int) -> None:
    """One-line errors for a ``scaling`` section (and ``render.repeats``) that cannot run."""
    bad = [c for c in sc.costs if c not in COSTS]
    if bad:
        raise ValueError(f"scaling.costs: unknown {bad}; choose from {', '.join(COSTS)}")
    for key in ("resolutions", "partitions", "lights", "ns", "leaf_counts", "triangle_counts"):
        vals = [int(v) for v in sc[key]]
        if not vals or min(vals) < (2 if key == "ns" else 1):
            raise ValueError(f"scaling.{key} must be a non-empty list of integers >= {2 if key == 'ns' else 1}, got {list(sc[key])}")
    for key in ("size", "bframe_size", "bframe_repeats", "leaves", "leaf_samples", "leaf_steps", "leaf_frame_size"):
        if int(sc[key]) < 1:
            raise ValueError(f"scaling.{key} must be >= 1, got {sc[key]}")
    if repeats < 1:
        raise ValueError(f"render.repeats must be >= 1, got {repeats}")
    bad = [int(v) for v in sc.leaf_counts if int(v) & (int(v) - 1)]
    if bad:
        raise ValueError(f"scaling.leaf_counts must be powers of two, got {bad}")


def run_scaling(cfg, run_dir: str) -> dict:
    """Every sweep of ``cfg.scaling.costs``; writes results.json and scaling.png into ``run_dir`` and
    prints the exponent table (see the module doc)."""
    from omegaconf import OmegaConf

    from bench.results import rows_bench_scaling
    from bench.results_plots import draw_figures
    from rrf.realtime.from_config import init_backend, load_scene_from_config

    backend = init_backend(cfg).variant
    record = {"config": resolved_config(cfg), "versions": package_versions()}
    sc = cfg.scaling
    repeats = int(cfg.render.repeats)
    check_section(sc, repeats)
    t_start = time.perf_counter()

    def log(msg):
        print(f"[scaling {time.perf_counter() - t_start:6.1f} s] {msg}", flush=True)

    scene = load_scene_from_config(cfg.scene)
    out = Path(run_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "config.yaml", lambda tmp: OmegaConf.save(cfg, tmp, resolve=True))
    res = {"kind": "bench_scaling", "info": {"scene": scene.name, "backend": backend, "repeats": repeats,
                                             "hidden": list(sc.hidden), "attributes": list(sc.attributes)},
           "machine": machine(), "costs": {}, **record}
    for cost in sc.costs:
        t0 = time.perf_counter()
        extra = {}
        if cost == "resolution":
            rows = sweep_resolution(scene, sc, repeats, log)
        elif cost == "partitions":
            rows = sweep_partitions(scene, sc, repeats, log)
        elif cost == "lights":
            rows = sweep_lights(scene, sc, repeats, int(cfg.seed), log)
        elif cost == "triangles":
            rows = sweep_triangles(out / "triangle_scenes", sc, repeats, log, synthetic_model, frame_tasks, frame_rows)
        elif cost == "leaves":
            rows, extra = sweep_leaves(scene, sc, repeats, int(cfg.seed), log,
                                       FrameTools(synthetic_model, frame_tasks, frame_rows))
        else:
            rows = sweep_bframes(scene, sc, cfg.reproject, repeats, log)
        res["costs"][cost] = {"x_name": X_NAMES[cost], "rows": rows, "fits": fits(rows), "seconds": time.perf_counter() - t0,
                              **extra}
        if cost == "bframes_n":  # the n - 1 B-frames of an interval: linear in n - 1, not in n
            sel = [r for r in rows if r["series"] == "all_bframes"]
            res["costs"][cost]["fits_extra"] = {"all_bframes vs n-1": loglog_fit([r["n"] - 1 for r in sel],
                                                                                 [r["ms"]["median"] for r in sel])}
        write_json_atomic(out / "results.json", res)  # partial results survive an interruption
    res["machine"]["loadavg_end"] = list(os.getloadavg())
    res["runtime_s"] = time.perf_counter() - t_start
    write_json_atomic(out / "results.json", res)
    files = {}
    try:
        files = draw_figures(rows_bench_scaling(out / "results.json", res), out)
    except Exception as exc:  # figures are a convenience; the JSON is the result
        log(f"figure skipped: {exc}")
    res["files"] = files
    write_json_atomic(out / "results.json", res)
    print(format_fits(res))
    log(f"wrote {out / 'results.json'}")
    return res


def format_fits(res: dict) -> str:
    """Markdown table: per cost and series, the x range, ms at its ends and the fitted exponent."""
    rows = []
    for cost, c in res["costs"].items():
        for s, f in c["fits"].items():
            sel = [r for r in c["rows"] if r["series"] == s]
            p = "-" if f.get("exponent") is None else f"{f['exponent']:.2f}"
            r2 = "-" if f.get("r2") is None else f"{f['r2']:.2f}"
            rows.append([cost, s, f"{sel[0]['x']}..{sel[-1]['x']} {c['x_name']}",
                         f"{sel[0]['ms']['median']:.2f} .. {sel[-1]['ms']['median']:.2f}", p, r2])
        for s, f in (c.get("fits_extra") or {}).items():
            p = "-" if f.get("exponent") is None else f"{f['exponent']:.2f}"
            r2 = "-" if f.get("r2") is None else f"{f['r2']:.2f}"
            rows.append([cost, s, "", "", p, r2])
    return markdown_table(["cost", "series", "x", "ms (median at first .. last x)", "exponent p (ms ~ x^p)", "R^2"], rows)
