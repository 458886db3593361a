"""The B-frame trade: time per displayed frame against error, one point per B-frame setting and n, beside
rendering every frame with the RRF and beside path tracing (``experiments.gather`` draws it from
``bench_reproject`` runs, e.g. the ``bframes_trade`` sweep).

From the rows of ``bench.results.gather``: a run's ``bframe`` rows (method ``bidirectional``, every alpha
of one n) give the B-frames' mean relMSE and PSNR against the ground truth (the same deterministic RRF
renderer at t + alpha, so rendering every frame with the RRF has error 0 by construction); its
``bframe_timing`` row gives, in the same run and at ``timing_size``, the B-frame ms, the RRF I-frame ms and
a path-traced frame's ms at ``reference_spp``. Per displayed frame, an interval of n frames shows one
I-frame and n - 1 B-frames: time (I + (n - 1) B) / n ms, relMSE (n - 1) / n times the B-frames' mean.
The figure's time axis divides by the same run's I-frame (``frame_vs_rrf``: 1 is rendering every frame
with the RRF), so runs on a machine whose load changes between them stay comparable.
"""
from __future__ import annotations

import math
import statistics
from pathlib import Path
from typing import Sequence

from report.figures import log_axes, pyplot, save_figure
from report.summary import num
from report.tables import markdown_table

#: The search settings a point is labelled with (config columns of the run), short names.
SETTINGS = (("reproject.iterations", "m"), ("reproject.nearest_iterations", "near"),
            ("reproject.latest_first", "latest_first"), ("reproject.latest_iterations", "latest_m"))


def _label(row: dict) -> str:
    return " ".join(f"{short}={row.get(col)}" for col, short in SETTINGS if row.get(col) is not None)


def trade_points(rows: Sequence[dict]) -> list[dict]:
    """One point per (run, n) with a timing row: n, label, B ms, I ms, frame_ms (per displayed frame),
    relmse (per displayed frame), B-frame mean psnr and psnr_inner, scene, run."""
    timing = {r.get("run"): r for r in rows if r.get("kind") == "bframe_timing"}
    bf = [r for r in rows if r.get("kind") == "bframe" and r.get("method") == "bidirectional" and r.get("run") in timing]
    out = []
    for run, n in dict.fromkeys((r["run"], int(num(r.get("n")))) for r in bf):
        sel = [r for r in bf if r["run"] == run and int(num(r.get("n"))) == n]
        t = timing[run]
        b_ms, i_ms = num(t.get("bframe_ms")), num(t.get("rrf_iframe_ms"))
        mean = lambda k: float(statistics.mean(num(r.get(k)) for r in sel))  # noqa: E731
        out.append({"scene": sel[0].get("scene"), "run": run, "n": n, "label": _label(sel[0]), "bframe_ms": b_ms,
                    "iframe_ms": i_ms, "frame_ms": (i_ms + (n - 1) * b_ms) / n,
                    "frame_vs_rrf": (i_ms + (n - 1) * b_ms) / n / i_ms, "path_vs_rrf": num(t.get("reference_ms")) / i_ms,
                    "relmse": (n - 1) / n * mean("relmse"), "psnr": mean("psnr"), "psnr_inner": mean("psnr_inner"),
                    "timing_size": t.get("width")})
    return out


def baselines(rows: Sequence[dict]) -> dict:
    """Median over the runs' timing rows: the RRF I-frame ms (every frame rendered: error 0 against this
    ground truth) and the path-traced frame's ms and spp."""
    t = [r for r in rows if r.get("kind") == "bframe_timing"]
    med = lambda k: float(statistics.median(num(r.get(k)) for r in t)) if t else math.nan  # noqa: E731
    return {"rrf_ms": med("rrf_iframe_ms"), "path_ms": med("reference_ms"), "path_spp": med("reference_spp")}


def trade_table(rows: Sequence[dict]) -> str:
    """The points as a Markdown table (fastest first), with the RRF and path-tracing rows."""
    pts = sorted(trade_points(rows), key=lambda p: p["frame_vs_rrf"])
    base = baselines(rows)
    head = ["setting", "n", "time / displayed frame, / RRF", "ms / displayed frame", "B ms", "I ms", "relMSE / displayed frame",
            "B PSNR", "B PSNR inside"]
    body = [[p["label"], p["n"], f"{p['frame_vs_rrf']:.3f}", f"{p['frame_ms']:.1f}", f"{p['bframe_ms']:.1f}", f"{p['iframe_ms']:.1f}",
             f"{p['relmse']:.2e}", f"{p['psnr']:.2f}", f"{p['psnr_inner']:.2f}"] for p in pts]
    body.append(["RRF every frame", 1, "1", f"{base['rrf_ms']:.1f}", "", f"{base['rrf_ms']:.1f}", "0 (the ground truth)", "", ""])
    path = statistics.median(p["path_vs_rrf"] for p in pts)
    if math.isfinite(path):
        body.append([f"path tracing {base['path_spp']:.0f} spp", 1, f"{path:.0f}", f"{base['path_ms']:.0f}", "", "",
                     "(not against this truth)", "", ""])
    return markdown_table(head, body)


def _scene_rows(rows: Sequence[dict], scene) -> list[dict]:
    """The rows of one scene's runs (a timing row and its run's B-frame rows share the run)."""
    runs = {r.get("run") for r in rows if r.get("kind") == "bframe" and r.get("scene") == scene}
    return [r for r in rows if r.get("run") in runs]


def draw_trade(rows: Sequence[dict], out_dir: str | Path) -> dict:
    """Per scene, ``bframe_trade_SCENE.png`` (time per displayed frame vs relMSE; RRF and path tracing as
    vertical lines) and beside it ``bframe_trade_SCENE.md`` (the table) in ``out_dir``;
    {"bframe_trade_SCENE": the figure's path}, {} without timed B-frame runs."""
    files = {}
    for scene in dict.fromkeys(p["scene"] for p in trade_points(rows)):
        files.update(_draw_scene(_scene_rows(rows, scene), scene, Path(out_dir)))
    return files


def _draw_scene(rows: Sequence[dict], scene, out: Path) -> dict:
    pts = trade_points(rows)
    out.mkdir(parents=True, exist_ok=True)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    labels = list(dict.fromkeys(p["label"] for p in pts))
    markers = "osD^vP*X"
    for i, lab in enumerate(labels):
        sel = sorted((p for p in pts if p["label"] == lab), key=lambda p: p["n"])
        ax.plot([p["frame_vs_rrf"] for p in sel], [p["relmse"] for p in sel], marker=markers[i % len(markers)], lw=0.8, label=lab)
        for p in sel:
            ax.annotate(f"n={p['n']}", (p["frame_vs_rrf"], p["relmse"]), fontsize=6, xytext=(3, 2), textcoords="offset points")
    base = baselines(rows)
    ax.axvline(1.0, color="k", ls="--", lw=1, label="RRF every frame (error 0 here)")
    path = statistics.median(p["path_vs_rrf"] for p in pts)
    if math.isfinite(path):
        ax.axvline(path, color="tab:gray", ls=":", lw=1, label=f"path tracing {base['path_spp']:.0f} spp")
    log_axes(ax)
    ax.set_xlabel(f"time per displayed frame / the run's RRF I-frame ({pts[0]['timing_size']}x{pts[0]['timing_size']})")
    ax.set_ylabel("relMSE per displayed frame vs the RRF at t + alpha")
    ax.set_title(f"{scene}: B-frame settings, time vs error", fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=6)
    png = save_figure(fig, out / f"bframe_trade_{scene}.png", dpi=100)
    (out / f"bframe_trade_{scene}.md").write_text(trade_table(rows) + "\n")
    return {f"bframe_trade_{scene}": png}
