"""The speed-accuracy figures of a results table (``bench.results``): per scene error against time per
frame with the Pareto front of the RRF settings and the path tracer's curve; model size and training
time against error; B-frame PSNR against ms with the baselines; the cost scaling curves with their
fitted exponents. ``python -m experiments.gather`` and the analysis notebook draw the same ones."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

from report.figures import draw_front, log_axes, pyplot, save_figure
from bench.results import bframe_points
from report.summary import num, pareto_front


def _scenes(rows, *kinds) -> list:
    return list(dict.fromkeys(r.get("scene") for r in rows if r.get("kind") in kinds and r.get("scene")))


def _size_key(label: str):
    """'20-10' -> (0, [20, 10]) for sorting network sizes; other labels after them."""
    try:
        return (0, [int(u) for u in str(label).split("-")])
    except ValueError:
        return (1, [str(label)])


def plot_trade(rows: Sequence[dict], metric: str = "relmse", ax=None, scene=None):
    """Error ``metric`` against time per frame: RRF settings (evaluated ``train`` rows and bench_rrf's
    ``rrf_frame``), their Pareto front, and the path tracer's curve (``path_tracer`` rows)."""
    plt = pyplot()
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(5.2, 3.8))
    rrf = [r for r in rows if r.get("kind") in ("train", "rrf_frame") and (scene is None or r.get("scene") == scene)
           and math.isfinite(num(r.get("frame_ms"))) and math.isfinite(num(r.get(metric)))]
    pt = sorted([r for r in rows if r.get("kind") == "path_tracer" and (scene is None or r.get("scene") == scene)
                 and math.isfinite(num(r.get(metric)))], key=lambda r: (str(r.get("source")), num(r.get("pt_spp"))))
    for src in dict.fromkeys(r.get("source") for r in pt):
        rs = [r for r in pt if r.get("source") == src]
        ax.plot([num(r["frame_ms"]) for r in rs], [num(r[metric]) for r in rs], "k.--", lw=1, ms=5,
                label="path tracer (spp ladder)" if src == pt[0].get("source") else None)
        for r in rs:
            ax.annotate(f"{int(num(r['pt_spp']))}", (num(r["frame_ms"]), num(r[metric])), fontsize=6,
                        xytext=(2, 2), textcoords="offset points")
    groups = sorted(dict.fromkeys(str(r.get("hidden") or r.get("label")) for r in rrf), key=_size_key)
    cmap = plt.get_cmap("viridis")
    for gi, g in enumerate(groups):
        rs = [r for r in rrf if str(r.get("hidden") or r.get("label")) == g]
        for opt, marker in (("adam", "o"), ("lm", "s"), (None, "^")):
            sel = [r for r in rs if (r.get("optimizer") == opt) or (opt is None and r.get("optimizer") not in ("adam", "lm"))]
            if sel:
                ax.scatter([num(r["frame_ms"]) for r in sel], [num(r[metric]) for r in sel], marker=marker, s=28,
                           color=cmap(gi / max(len(groups) - 1, 1)), edgecolor="k", linewidth=0.4, zorder=3,
                           label=(f"RRF {g}" if rs[0].get("hidden") else g) + (f" ({opt})" if opt else ""))
                for r in sel:
                    if r.get("num_partitions") is not None:
                        ax.annotate(f"L{r['num_partitions']}", (num(r["frame_ms"]), num(r[metric])), fontsize=5,
                                    xytext=(2, -6), textcoords="offset points", color="0.3")
    if rrf:
        pts = [(num(r["frame_ms"]), num(r[metric])) for r in rrf]
        draw_front(ax, pts, color="tab:red", lw=1.2, label="RRF Pareto front", zorder=2)
    log_axes(ax)
    ax.set_xlabel("time per frame (ms)")
    ax.set_ylabel({"relmse": "relMSE", "flip": "FLIP", "psnr": "PSNR (dB)"}.get(metric, metric))
    ax.set_title(f"{scene or 'all scenes'}: {metric} vs time", fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    if rrf or pt:
        ax.legend(fontsize=6, loc="best")
    else:
        ax.text(0.5, 0.5, f"no {metric} values", transform=ax.transAxes, ha="center", fontsize=8)
    return ax


def plot_vs(rows: Sequence[dict], x: str, y: str = "val_relmse_indirect", ax=None, scene=None, xlabel=None):
    """``y`` (error) against ``x`` (model_bytes, train_s, ...) for ``train`` rows, with the Pareto front."""
    plt = pyplot()
    if ax is None:
        _, ax = plt.subplots(figsize=(5.2, 3.8))
    rs = [r for r in rows if r.get("kind") == "train" and (scene is None or r.get("scene") == scene)
          and math.isfinite(num(r.get(x))) and math.isfinite(num(r.get(y)))]
    groups = sorted(dict.fromkeys(str(r.get("hidden")) for r in rs), key=_size_key)
    cmap = plt.get_cmap("viridis")
    for gi, g in enumerate(groups):
        sel = [r for r in rs if str(r.get("hidden")) == g]
        ax.scatter([num(r[x]) for r in sel], [num(r[y]) for r in sel], s=28, color=cmap(gi / max(len(groups) - 1, 1)),
                   edgecolor="k", linewidth=0.4, zorder=3, label=f"RRF {g}")
        for r in sel:
            ax.annotate(f"L={r.get('num_partitions')}", (num(r[x]), num(r[y])), fontsize=6, xytext=(2, 2),
                        textcoords="offset points")
    if rs:
        draw_front(ax, [(num(r[x]), num(r[y])) for r in rs], color="tab:red", lw=1.2, label="Pareto front")
        ax.legend(fontsize=6)
    log_axes(ax)
    ax.set_xlabel(xlabel or x)
    ax.set_ylabel(y)
    ax.set_title(f"{scene or 'all scenes'}: {y} vs {x}", fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    return ax


def plot_bframes(rows: Sequence[dict], ax=None, scene=None, metric: str = "psnr"):
    """B-frame PSNR (or ``psnr_inner``) against ms: the bidirectional settings (Pareto front) and the baselines."""
    plt = pyplot()
    if ax is None:
        _, ax = plt.subplots(figsize=(5.2, 3.8))
    pts = [p for p in bframe_points(rows, metric) if scene is None or p["scene"] == scene]
    methods = list(dict.fromkeys(p["method"] for p in pts))
    markers = dict(bidirectional="o", bidirectional_farther="D", reverse="s", splat="^", crossfade="v", minterpolate="P")
    ns = sorted({int(num(p["n"])) for p in pts if math.isfinite(num(p["n"]))})
    cmap = plt.get_cmap("plasma")
    for m in methods:
        sel = [p for p in pts if p["method"] == m]
        ax.scatter([p["ms"] for p in sel], [p["psnr"] for p in sel], marker=markers.get(m, "x"), s=30,
                   c=[cmap(ns.index(int(num(p["n"]))) / max(len(ns) - 1, 1)) if p["n"] is not None else "k" for p in sel],
                   edgecolor="k", linewidth=0.4, label=m, zorder=3)
    bid = [p for p in pts if str(p["method"]).startswith("bidirectional")]
    if bid:
        # maximise PSNR, minimise ms: front on (ms, -psnr)
        idx = pareto_front([p["ms"] for p in bid], [-p["psnr"] for p in bid])
        ax.step([bid[i]["ms"] for i in idx], [bid[i]["psnr"] for i in idx], where="post", color="tab:red", lw=1.2,
                label="bidirectional Pareto front")
    if ns:
        ax.text(0.01, 0.01, "colour: n = " + ", ".join(map(str, ns)) + " (dark to light)", transform=ax.transAxes, fontsize=6)
    log_axes(ax, y=False)
    ax.set_xlabel("ms per B-frame")
    what = "PSNR off edges and border band" if metric == "psnr_inner" else "PSNR"
    ax.set_ylabel(f"{what} (dB)")
    ax.set_title(f"{scene or 'all scenes'}: B-frames, {what} vs time", fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    if pts:
        ax.legend(fontsize=6)
    return ax


def plot_scaling(rows: Sequence[dict], cost: str, ax=None):
    """One cost of bench_scaling: ms against its x on log-log, one line per series, fitted exponent."""
    plt = pyplot()
    if ax is None:
        _, ax = plt.subplots(figsize=(4.2, 3.4))
    rs = [r for r in rows if r.get("kind") == "scaling" and r.get("cost") == cost]
    for s in dict.fromkeys(r.get("series") for r in rs):
        sel = sorted([r for r in rs if r.get("series") == s], key=lambda r: num(r.get("x")))
        x = [num(r["x"]) for r in sel]
        y = [num(r["ms"]) for r in sel]
        lo = [max(num(r["ms"]) - num(r.get("ms_min"), num(r["ms"])), 0) for r in sel]
        hi = [max(num(r.get("ms_max"), num(r["ms"])) - num(r["ms"]), 0) for r in sel]
        p = sel[0].get("exponent") if sel else None
        ax.errorbar(x, y, yerr=[lo, hi], marker="o", ms=3, lw=1, capsize=2,
                    label=f"{s} (p={num(p):.2f})" if p is not None and math.isfinite(num(p)) else str(s))
    log_axes(ax)
    ax.set_xlabel(str(rs[0].get("x_name")) if rs else "x")
    ax.set_ylabel("ms (median, min-max)")
    ax.set_title(f"scaling: {cost}", fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    if rs:
        ax.legend(fontsize=6)
    return ax


def draw_figures(rows: Sequence[dict], out_dir: str | Path) -> dict:
    """Every figure the rows support, as PNGs in out_dir; {name: path}."""
    plt = pyplot()
    out_dir = Path(out_dir)
    files = {}
    for scene in _scenes(rows, "train", "rrf_frame", "path_tracer"):
        has_time = any(r.get("kind") in ("train", "rrf_frame", "path_tracer") and r.get("scene") == scene
                       and math.isfinite(num(r.get("frame_ms"))) for r in rows)
        if has_time:
            fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
            plot_trade(rows, "relmse", axs[0], scene)
            plot_trade(rows, "flip", axs[1], scene)
            files[f"trade_{scene}"] = save_figure(fig, out_dir / f"trade_{scene}.png", dpi=90)
        tr = [r for r in rows if r.get("kind") == "train" and r.get("scene") == scene]
        if tr:
            fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
            plot_vs(rows, "model_bytes", ax=axs[0], scene=scene, xlabel="model size (bytes)")
            plot_vs(rows, "train_s", ax=axs[1], scene=scene, xlabel="training time (s)")
            files[f"size_time_{scene}"] = save_figure(fig, out_dir / f"size_time_{scene}.png", dpi=90)
    for scene in _scenes(rows, "bframe"):
        inner = any(r.get("kind") == "bframe" and r.get("scene") == scene and math.isfinite(num(r.get("psnr_inner")))
                    for r in rows)
        fig, axs = plt.subplots(1, 2 if inner else 1, figsize=(11 if inner else 5.6, 4), squeeze=False)
        plot_bframes(rows, axs[0][0], scene)
        if inner:
            plot_bframes(rows, axs[0][1], scene, "psnr_inner")
        files[f"bframes_{scene}"] = save_figure(fig, out_dir / f"bframes_{scene}.png", dpi=90)
    costs = list(dict.fromkeys(r.get("cost") for r in rows if r.get("kind") == "scaling"))
    if costs:
        fig, axs = plt.subplots(1, len(costs), figsize=(4.2 * len(costs), 3.4), squeeze=False)
        for ax, c in zip(axs[0], costs):
            plot_scaling(rows, c, ax)
        files["scaling"] = save_figure(fig, out_dir / "scaling.png", dpi=90)
    return files
