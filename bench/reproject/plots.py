"""Figures of the reprojection benchmark: PSNR against n, speed and cost, fail fraction against speed
(plots/), and the glossy case's ground truth / ours / error triplet (glossy/)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from report.figures import pyplot, save_figure, save_png


def glossy_triplet(folder, images: dict, title: str, prefix: str = "") -> dict:
    """ground truth / ours / error (|sRGB difference|, max over channels) as PNGs and one figure."""
    import matplotlib

    plt = pyplot()
    from frames.metrics import psnr, srgb_encode, to_png_uint8

    folder = Path(folder)
    gt, ours = images["gt"], images["ours"]
    err = np.abs(srgb_encode(ours) - srgb_encode(gt)).max(axis=-1)
    vmax = 0.25
    cmap = matplotlib.colormaps["magma"]
    files = {}
    for name, img in (("gt", to_png_uint8(gt)), ("ours", to_png_uint8(ours)),
                      ("error", (cmap(np.clip(err / vmax, 0, 1))[..., :3] * 255 + 0.5).astype(np.uint8))):
        p = folder / f"{prefix}{name}.png"
        save_png(p, img)
        files[f"{prefix}{name}"] = str(p)
    fig, ax = plt.subplots(1, 3, figsize=(12, 4.3))
    for a, (lab, im) in zip(ax, (("ground truth", srgb_encode(gt)), (f"ours ({psnr(ours, gt):.2f} dB)", srgb_encode(ours)))):
        a.imshow(im)
        a.set_title(lab)
    h = ax[2].imshow(err, cmap="magma", vmin=0, vmax=vmax)
    ax[2].set_title("|error| (sRGB, max over RGB)")
    fig.colorbar(h, ax=ax[2], fraction=0.046)
    for a in ax:
        a.axis("off")
    fig.suptitle(title)
    p = folder / f"{prefix}triplet.png"
    save_figure(fig, p, dpi=110)
    files[f"{prefix}triplet"] = str(p)
    return files


@dataclass(frozen=True)
class PlotCases:
    """The case summaries a figure draws (light cases left out) and what every figure shares: the
    methods and their colours, the scenarios, speeds and ns, and the n of the single-n figures."""
    cases: list
    methods: list
    color: dict
    scenarios: list
    speeds: list
    ns: list
    n_ref: int


def _plot_cases(result: dict) -> PlotCases | None:
    cases = [c for c in result["summary"] if c["scenario"] != "light"]
    if not cases:
        return None
    methods = list(dict.fromkeys(m for c in cases for m in c["methods"]))
    ns = sorted({c["n"] for c in cases})
    return PlotCases(cases, methods, {m: f"C{i}" for i, m in enumerate(methods)},
                     list(dict.fromkeys(c["scenario"] for c in cases)), list(dict.fromkeys(c["speed"] for c in cases)),
                     ns, result["target_n"] if result["target_n"] in ns else ns[len(ns) // 2])


def _px_axis(a, xs) -> None:
    """A log x axis of displacements in px, ticks at the measured values."""
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    a.set_xscale("log")
    a.set_xticks(sorted({round(float(x), 1) for x in xs}))
    a.xaxis.set_major_formatter(ScalarFormatter())
    a.xaxis.set_minor_formatter(NullFormatter())


def _save_with_legend(fig, ax, path) -> str:
    """One legend above the panels (from ``ax``), then save the figure."""
    h, l = ax.get_legend_handles_labels()
    fig.legend(h, l, loc="lower center", ncol=min(len(l), 6), fontsize=8, bbox_to_anchor=(0.5, 1.0))
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def _psnr_vs_n(plt, pc: PlotCases, path) -> str:
    """PSNR vs n, one panel per scenario x speed."""
    scen, speeds = pc.scenarios, pc.speeds
    fig, axes = plt.subplots(len(scen), len(speeds), figsize=(4 * len(speeds), 3.2 * len(scen)), squeeze=False, sharey=True)
    for i, sc in enumerate(scen):
        for j, sp in enumerate(speeds):
            a = axes[i][j]
            cs = sorted([c for c in pc.cases if c["scenario"] == sc and c["speed"] == sp], key=lambda c: c["n"])
            for m in pc.methods:
                pts = [(c["n"], c["methods"][m]["psnr"]) for c in cs if m in c["methods"]]
                if pts:
                    a.plot(*zip(*pts), "o-", color=pc.color[m], label=m)
            px = cs[0]["max_px"] if cs else float("nan")
            a.set_title(f"{sc} / {sp} ({px:.1f} px)")
            a.set_xscale("log", base=2)
            a.set_xlabel("n")
            a.grid(alpha=0.3)
            if j == 0:
                a.set_ylabel("PSNR (dB)")
    return _save_with_legend(fig, axes[0][0], path)


def _psnr_vs_speed(plt, pc: PlotCases, path) -> str:
    """PSNR vs speed (measured max displacement), one panel per scenario, at n_ref."""
    fig, axes = plt.subplots(1, len(pc.scenarios), figsize=(4.5 * len(pc.scenarios), 3.5), squeeze=False, sharey=True)
    for a, sc in zip(axes[0], pc.scenarios):
        cs = sorted([c for c in pc.cases if c["scenario"] == sc and c["n"] == pc.n_ref], key=lambda c: c["max_px"])
        for m in pc.methods:
            pts = [(c["max_px"], c["methods"][m]["psnr"]) for c in cs if m in c["methods"]]
            if pts:
                a.plot(*zip(*pts), "o-", color=pc.color[m], label=m)
        _px_axis(a, [c["max_px"] for c in cs])
        a.set_title(f"{sc}, n = {pc.n_ref}")
        a.set_xlabel("max displacement between I-frames (px)")
        a.grid(alpha=0.3)
    axes[0][0].set_ylabel("PSNR (dB)")
    return _save_with_legend(fig, axes[0][0], path)


def _psnr_vs_ms(plt, pc: PlotCases, ablation: list, path) -> str:
    """PSNR vs ms: every case at n_ref (small), the mean per method (large); ablation variants too."""
    fig, a = plt.subplots(figsize=(6, 4.2))
    for m in pc.methods:
        pts = [(c["methods"][m]["ms"], c["methods"][m]["psnr"]) for c in pc.cases if c["n"] == pc.n_ref and m in c["methods"]]
        if pts:
            x, y = zip(*pts)
            a.scatter(x, y, s=12, color=pc.color[m], alpha=0.4)
            a.scatter([np.median(x)], [np.mean(y)], s=80, color=pc.color[m], edgecolor="k", label=m)
    abn = [r for r in ablation if r["n"] == pc.n_ref]
    for v in dict.fromkeys(r["variant"] for r in abn):
        rs = [r for r in abn if r["variant"] == v]
        x, y = float(np.median([r["ms"] for r in rs])), float(np.mean([r["psnr"] for r in rs]))
        a.scatter([x], [y], marker="x", color="k", s=25)
        a.annotate(v, (x, y), fontsize=6, xytext=(3, 3), textcoords="offset points")
    a.set_xscale("log")
    a.set_xlabel("ms per B-frame (median)")
    a.set_ylabel("PSNR (dB)")
    a.set_title(f"quality vs cost, n = {pc.n_ref} (x: seed ablation)")
    a.grid(alpha=0.3)
    a.legend(fontsize=8)
    save_figure(fig, path, dpi=110)
    return str(path)


def _fail_vs_speed(plt, pc: PlotCases, path) -> str:
    """Fail fraction vs speed of the methods with a fail mask (every n for ours, n_ref for the others)."""
    fig, axes = plt.subplots(1, len(pc.scenarios), figsize=(4.5 * len(pc.scenarios), 3.5), squeeze=False, sharey=True)
    for a, sc in zip(axes[0], pc.scenarios):
        for m in ("bidirectional", "reverse", "splat"):
            for n, ls in zip(pc.ns, ("-", "--", ":", "-.")):
                cs = sorted([c for c in pc.cases if c["scenario"] == sc and c["n"] == n and m in c["methods"]], key=lambda c: c["max_px"])
                if cs and (m == "bidirectional" or n == pc.n_ref):
                    a.plot([c["max_px"] for c in cs], [100 * c["methods"][m]["fail_fraction"] for c in cs], "o" + ls,
                           color=pc.color.get(m, "k"), label=f"{m} n={n}", ms=4)
        _px_axis(a, [c["max_px"] for c in pc.cases if c["scenario"] == sc])
        a.set_yscale("symlog", linthresh=0.01)
        a.set_title(sc)
        a.set_xlabel("max displacement between I-frames (px)")
        a.grid(alpha=0.3)
    axes[0][0].set_ylabel("fail fraction (%)")
    axes[0][0].legend(fontsize=7)
    save_figure(fig, path, dpi=110)
    return str(path)


def make_plots(folder, result: dict) -> dict:
    """The four figures of a results record into ``folder``: {name: path}; none without a motion case."""
    plt = pyplot()
    folder = Path(folder)
    pc = _plot_cases(result)
    if pc is None:
        return {}
    return {"psnr_vs_n": _psnr_vs_n(plt, pc, folder / "psnr_vs_n.png"),
            "psnr_vs_speed": _psnr_vs_speed(plt, pc, folder / "psnr_vs_speed.png"),
            "psnr_vs_ms": _psnr_vs_ms(plt, pc, result.get("ablation") or [], folder / "psnr_vs_ms.png"),
            "fail_vs_speed": _fail_vs_speed(plt, pc, folder / "fail_vs_speed.png")}
