"""Markdown tables, the target sentences and plots of a benchmark result (``experiments.bench_rrf``); files
are written atomically."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from bench.seams import seams_line
from report.figures import pyplot, save_figure
from report.tables import markdown_table, median_range, sig


def met_word(value: float, target: float, met: str, missed: str) -> str:
    """``met`` / ``missed`` for value <= target; "no target" where the scene has none (NaN: an XML scene
    without a ``bench.targets`` entry)."""
    if target != target:
        return "no target"
    return met if value <= target else missed


def error_table(res: dict) -> str:
    rows = []
    for name, sc in res["scenes"].items():
        e = sc.get("errors")
        if not e:
            continue
        s, im = e["samples"], e["images"]["hit_pixels"]
        ia = e["images"]["all_pixels"]
        rows.append([name, sc["main_budget"], sig(e["target"], 3), sig(s["measured"]), sig(s["ref_noise_one"]),
                     sig(s["est_true"]), sig(s["vs_mean_of_refs"]), sig(im["measured"]), sig(im["ref_noise_one"]),
                     sig(im["est_true"]), sig(ia["measured"]),
                     met_word(s["measured"], e["target"], "yes", "no"),
                     met_word(s["est_true"], e["target"], "yes", "no")])
    return markdown_table(["scene", "budget", "target", "samples: measured", "ref noise (one ref)", "est. true",
                   "vs mean of 2 refs", "images (hit px): measured", "ref noise", "est. true",
                   "images (all px): measured", "measured <= target", "est. true <= target"], rows)


def user_split_table(res: dict) -> str:
    rows = []
    for name, sc in res["scenes"].items():
        u = sc.get("user_split")
        if not u:
            continue
        c = sc.get("coverage") or {}
        cov = (f"{c.get('distinct_lights')} lights, {c.get('distinct_cameras')} cameras, fov "
               f"{sig(c['fov_range'][0], 3)}-{sig(c['fov_range'][1], 3)}, {c.get('samples')} samples") if c.get("fov_range") else "-"
        rows.append([name, u["configs"], f"{u['width']}x{u['height']}", u["reference_spp"], cov,
                     sig(u["rrf_relmse"]["mean"]), sig(u["rrf_relmse"]["worst"]), sig(u["pt_relmse"]["mean"]),
                     sig(u["pt_relmse"]["worst"]), f"{u['configs_rrf_relmse_le_pt']}/{u['configs']}",
                     sig(u["rrf_flip"]["mean"], 3), sig(u["rrf_flip"]["worst"], 3), sig(u["pt_flip"]["mean"], 3),
                     sig(u["pt_flip"]["worst"], 3), sig(u["flip_ratio"], 3),
                     "yes" if u["relmse_target_met"] else "no", "yes" if u["flip_target_met"] else "no"])
    return markdown_table(["scene", "configs", "size", "ref spp", "training coverage", "RRF relMSE mean", "RRF worst",
                           "PT relMSE mean", "PT worst", "configs RRF <= PT", "RRF FLIP mean", "RRF FLIP worst",
                           "PT FLIP mean", "PT FLIP worst", "FLIP RRF/PT", "worst RRF <= worst PT", "FLIP <= 0.7x"], rows)


def user_split_sheet(rec: dict, images: list, path: Path, worst: int) -> str:
    """Contact sheet of the ``worst`` configurations by RRF indirect relMSE: one row each, columns
    RRF | path tracer | reference (indirect, 3x exposure, sRGB) | RRF error | PT error (per-pixel relMSE,
    frames.metrics.relmse_map, sqrt-scaled, the sheet's 99.5th percentile at the top of magma). Returns the path."""
    from matplotlib import colormaps

    from report.figures import save_png
    from frames.metrics import relmse_map, to_png_uint8

    order = np.argsort([-r["rrf_relmse"] for r in rec["per_config"]])[:worst]
    errs = [(relmse_map(images[k][0], images[k][2]), relmse_map(images[k][1], images[k][2])) for k in order]
    top = float(np.percentile(np.sqrt(np.concatenate([np.r_[a.ravel(), b.ravel()] for a, b in errs])), 99.5)) or 1.0
    cmap = colormaps["magma"]
    emap = lambda e: (cmap(np.clip(np.sqrt(e) / top, 0, 1))[..., :3] * 255 + 0.5).astype(np.uint8)  # noqa: E731
    rows = []
    for k, (ea, eb) in zip(order, errs):
        rrf, pt, ref = images[k]
        tiles = [to_png_uint8(3.0 * rrf), to_png_uint8(3.0 * pt), to_png_uint8(3.0 * ref), emap(ea), emap(eb)]
        gap = np.full((rrf.shape[0], 2, 3), 255, np.uint8)
        rows.append(np.concatenate(sum(([t, gap] for t in tiles), [])[:-1], 1))
        rows.append(np.full((2, rows[-1].shape[1], 3), 255, np.uint8))
    return save_png(path, np.concatenate(rows[:-1], 0))


def rate_table(res: dict) -> str:
    rows = []
    for name, sc in res["scenes"].items():
        r = sc.get("rates")
        if not r:
            continue
        g, b = r["stage"], r["stage"]["grouped_breakdown"]
        rows.append([name, g["num_hits"], median_range(g["grouped"]["seconds"], 1e3), median_range(g["grouped"]["gflops"], 1, 3),
                     sig(r["render_stage_gflops"], 3), median_range(b["plan_seconds"], 1e3), median_range(b["kernel_gflops"], 1, 3),
                     f"{b['tile']} x {b['n_tiles']} ({sig(b['padding_factor'], 3)}x)",
                     median_range(r["dense_mlp"]["gflops"], 1, 3), median_range(r["matmul"]["gflops"], 1, 3),
                     f"{100 * r['grouped_over_matmul']:.1f} %", f"{100 * r['grouped_over_dense_mlp']:.1f} %",
                     f"{100 * r['dense_mlp_over_matmul']:.1f} %",
                     median_range(g["gather"]["gflops"], 1, 3), f"{100 * r['gather_over_matmul']:.2f} %",
                     " / ".join(sig(x["gflops"].get("per_cpu_s"), 3) for x in (g["grouped"], r["dense_mlp"], r["matmul"])),
                     f"{100 * r['cpu_time_ratios']['grouped_over_matmul']:.1f} % / "
                     f"{100 * r['cpu_time_ratios']['grouped_over_dense_mlp']:.0f} %"])
    return markdown_table(["scene", "hit px", "grouped ms", "grouped GFLOP/s", "in-frame rrf stage GFLOP/s", "host plan ms",
                   "kernel-only GFLOP/s", "tiles (padding)", "dense MLP GFLOP/s", "matmul GFLOP/s",
                   "grouped / matmul", "grouped / dense MLP", "dense MLP / matmul", "gather GFLOP/s",
                   "gather / matmul", "GFLOP per CPU-s: grouped / dense / matmul",
                   "per CPU-s: grouped / matmul, grouped / dense"], rows)


def equal_quality_table(res: dict) -> str:
    rows = []
    for name, sc in res["scenes"].items():
        q = sc.get("equal_quality")
        if not q:
            continue
        f, it = q["fit"], q["pt_at_rrf_error_interpolated"]
        rows.append([name, f"{q['width']}x{q['height']}", median_range(q["rrf_total_ms"]), sig(q["rrf_relmse"]),
                     sig(f["reference_noise"], 2), sig(f["rrf_true_relmse"]), q["ladder"][-1]["spp"],
                     sig(f["spp"], 3), sig(1e3 * f["seconds_per_spp"], 3), sig(f["seconds"], 3), sig(q["speedup"], 3),
                     f"{sig(q['speedup_interpolated'], 3)} ({it['how']})", q["reference_spp"],
                     f"{100 * q['rrf_error_share_top_0.1pct_pixels']:.0f} %", q["unlit_surface_pixels"],
                     sig(q["rrf_relmse_kept"]), sig(q["fit_kept"]["spp"], 3), sig(q["speedup_kept"], 3)])
    return markdown_table(["scene", "size", "RRF frame ms", "RRF relMSE (measured)", "reference noise", "RRF relMSE (true, est.)",
                   "ladder top spp", "PT spp at equal error", "PT ms/spp (median)", "PT seconds", "speed-up",
                   "speed-up (raw log-log interp.)", "reference spp", "RRF error in top 0.1 % px",
                   "unlit surface px (excluded below)", "RRF relMSE w/o them", "PT spp w/o them",
                   "speed-up w/o them"], rows)


def training_table(res: dict) -> str:
    rows = []
    for name, sc in res["scenes"].items():
        for b, t in sc.get("training", {}).items():
            rows.append([name, b, "cached" if t["loaded_from_cache"] else "trained now",
                         "cached" if t["data_was_cached"] else "generated", sig(t["datagen_s"], 3),
                         sig(t["train_s"], 3), t["num_partitions"], _stops_cell(t.get("leaves_stopped_by")),
                         t["num_params"], sig(t["model_bytes"] / 1e6, 3),
                         t["views_train"], _coverage_cell(t.get("coverage")), t["spp"], sig(t["val_relmse_indirect"]),
                         sig(t["test_relmse_indirect"])])
    return markdown_table(["scene", "budget", "model", "data when trained", "datagen s", "train s", "leaves",
                   "leaves stopped by (threshold / noise / depth / leaf budget / samples)", "params", "MB",
                   "train views", "coverage (lights / cameras / fov / samples)", "spp", "val relMSE", "test relMSE"], rows)


def _stops_cell(by) -> str:
    """Why the leaves stopped splitting (rrf.model.ensemble.STOP_REASONS), as counts."""
    if not by:
        return "-"
    keys = ("error_threshold", "noise", "max_depth", "max_leaves", "min_samples")
    cell = " / ".join(str(by.get(k, 0)) for k in keys)
    extra = [f"+{by[k]} {k.replace('_', ' ')}" for k in ("time_budget", "unsplit") if by.get(k)]
    return cell + (f" ({', '.join(extra)})" if extra else "")


def _coverage_cell(c) -> str:
    if not c or not c.get("fov_range"):
        return "-"
    return (f"{c['distinct_lights']} / {c['distinct_cameras']} / {sig(c['fov_range'][0], 3)}-{sig(c['fov_range'][1], 3)} "
            f"/ {c.get('samples', '-')}")


def optimizer_table(res: dict) -> str:
    o = res.get("optimizer_race")
    if not o:
        return ""
    rows = []
    for k in ("adam", "lm"):
        c = o[k]
        rows.append([k, c["iterations"], sig(c["seconds"], 3), sig(c["seconds_per_iteration"], 3), sig(c["final_val_relmse"]),
                     sig(c["best_val_relmse"]), sig(c["time_to_target"], 3)])
    head = ["optimizer", "iterations / steps", "train s", "s per it.", "final val relMSE", "best val relMSE",
            f"s to val relMSE {sig(o['target_val_relmse'])}"]
    return markdown_table(head, rows)


def stage_table(res: dict) -> str:
    """Per scene: the stages of frames in motion (camera, light and object moving; warm-up excluded)
    and, labelled, of repeats of one warmed view (results without it show only the first row)."""
    rows = []
    for name, sc in res["scenes"].items():
        st = sc.get("stages")
        if not st:
            continue
        runs = [(f"in motion ({st.get('motion_frames', '?')} frames)" if "ms_warmed_view" in st else "one view", st["ms"])]
        if "ms_warmed_view" in st:
            runs.append((f"one warmed view ({st['repeats']} repeats)", st["ms_warmed_view"]))
        for label, s in runs:
            rows.append([name, label, f"{st['width']}x{st['height']}", sig(st["model_bytes"] / 1e6, 3), st["num_partitions"],
                         median_range(s["gbuffer"]), median_range(s["direct"]), median_range(s["traversal"]),
                         median_range(s["rrf"]), median_range(s["total"]), sig(1000.0 / s["total"]["median"], 3)])
    return markdown_table(["scene", "frames timed", "size", "RRF size MB", "leaves", "G-buffer ms", "direct ms",
                           "traversal ms", "RRF eval. ms", "total ms", "fps"], rows)


def _size(res: dict) -> str:
    for sc in res["scenes"].values():
        if sc.get("stages"):
            return f"{sc['stages']['width']}x{sc['stages']['height']}"
    return "-"


def markdown(res: dict, files: dict) -> str:
    m = res["machine"]
    parts = [
        "# RRF benchmark",
        "",
        f"Machine: {m['cpu_count']} CPU cores ({m['platform']}), JAX backend {m['jax_backend']}, Mitsuba "
        f"{res['backend']}. Shared machine: timings are noisy; every timing is median (min-max) of several "
        "runs after a warm-up, compare only numbers from the same run. Runtime of this benchmark: "
        f"{res['runtime_s']:.0f} s.",
        "",
        "## 1. Indirect relMSE on the test split (unseen lights and cameras)",
        "",
        "Measured against a reference path-traced at the training spp; the reference's own noise is half "
        "the relMSE between two references with independent seeds, and measured = true error + that noise "
        "(in expectation), so est. true = measured - noise.",
        "",
        error_table(res),
        "",
        "### User-like split",
        "",
        "Random (light, camera, fov) configurations inside each scene's boxes, from a seed stream of their own "
        "(neither training, validation nor test views). The RRF frame and a path-traced frame are both scored "
        "against one high-spp pixel-centre reference: indirect relMSE and HDR-FLIP of the indirect channel. "
        "Targets: worst RRF relMSE <= worst path-tracer relMSE, mean RRF FLIP <= 0.7x the path tracer's. "
        "Contact sheets (worst configurations by RRF relMSE; RRF | PT | reference indirect at 3x exposure | "
        "RRF error | PT error): " + ", ".join(f"[{n}]({Path(sc['user_split']['sheet']).name})"
                                              for n, sc in res["scenes"].items()
                                              if (sc.get("user_split") or {}).get("sheet")) + ".",
        "",
        user_split_table(res),
        "",
        f"## 2. RRF evaluation rate (grouped, {_size(res)})",
        "",
        "FLOPs = 2 x sum over layers of in x out per hit pixel and light. 'grouped' = the renderer's rrf stage "
        "(host-side tile plan + kernel); 'dense MLP' = one network's layer stack over all hit pixels, no grouping (the fastest of samples-major, features-major and features-major in cache-sized chunks); "
        "'matmul' = jitted jnp.dot of two 2048x2048 float32 matrices.",
        "",
        rate_table(res),
        "",
        "## 3. Equal-quality speed against Mitsuba path tracing",
        "",
        "Both the RRF frame and the path-traced images are compared with one independent high-spp path-traced "
        "reference (same view, size, light; errors over every eq_stride-th pixel of each axis, an unbiased "
        "subsample of the full-image relMSE; times for the whole frame). Path tracing's relMSE a (1/spp + 1/R) is fitted on the "
        "ladder (R = reference spp), the RRF's error is corrected by the reference noise a / R, and the needed spp "
        "a / error is timed at the ladder's median ms per spp.",
        "",
        equal_quality_table(res),
        "",
        "## 4. Training time",
        "",
        training_table(res),
        "",
    ]
    o = res.get("optimizer_race")
    if o:
        parts += [
            f"LM against Adam on one small problem ({o['problem']['scene']}, {o['problem']['leaves']} fixed leaves x "
            f"<= {o['problem']['max_samples_per_leaf']} samples, hidden {o['problem']['hidden']}); target = the "
            "best validation relMSE Adam reaches in its budget:",
            "",
            optimizer_table(res),
            "",
            o.get("summary", ""),
            "",
        ]
    parts += ["## 5. Per-stage timing (ms)", "", stage_table(res), "", "## Plots", ""]
    parts += [f"![{k}]({v})" for k, v in files.items()]
    parts += ["", "## Targets", ""]
    parts += [f"- {line}" for line in res.get("target_summary", [])]
    return "\n".join(parts) + "\n"


def _finish_loglog(fig, ax, xlabel: str, ylabel: str, title: str, legend_size: int, path: Path) -> None:
    """Log-log axes with labels, title, grid and legend; then save the figure (PNG, 110 dpi)."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=legend_size)
    fig.tight_layout()
    save_figure(fig, path, dpi=110, tight=False)


def plots(res: dict, out_dir: Path) -> dict:
    """Pareto view (error vs time per frame, RRF and the path-tracing ladder), model size vs error and
    the optimizer race; returns {title: file name}."""
    plt = pyplot()

    files = {}
    scenes = [(n, s) for n, s in res["scenes"].items() if s.get("equal_quality")]
    if scenes:
        fig, ax = plt.subplots(figsize=(6.4, 4.6))
        for k, (name, sc) in enumerate(scenes):
            q = sc["equal_quality"]
            c = f"C{k}"
            t = [r["seconds"]["median"] for r in q["ladder"]]
            e = [r["relmse"] for r in q["ladder"]]
            ax.plot(t, e, "o-", color=c, label=f"{name}: path tracing (spp ladder)")
            for r in q["ladder"]:
                ax.annotate(str(r["spp"]), (r["seconds"]["median"], r["relmse"]), fontsize=6, color=c)
            f = q["fit"]
            if np.isfinite(f["spp"]):
                ss = np.geomspace(1, max(f["spp"], q["ladder"][-1]["spp"]) * 1.5, 50)
                ax.plot(ss * f["seconds_per_spp"], f["a"] * (1 / ss + 1 / q["reference_spp"]), "--", lw=0.8, color=c,
                        label=f"{name}: fit a (1/spp + 1/R)")
            ax.plot([q["rrf_total_ms"]["median"] / 1e3], [q["rrf_relmse"]], "*", ms=14, color=c, label=f"{name}: RRF frame")
        _finish_loglog(fig, ax, "seconds per frame", "relMSE vs high-spp reference (full image)", "Error vs time per frame",
                       7, out_dir / "pareto.png")
        files["error vs time per frame"] = "pareto.png"
    pts = []
    for name, sc in res["scenes"].items():
        for b, t in sc.get("training", {}).items():
            pts.append((name, b, t["model_bytes"] / 1e6, t["test_relmse_indirect"]))
    for x in res.get("extra_models", []):
        pts.append((x["scene"], x["label"], x["model_bytes"] / 1e6, x["test_relmse_indirect"]))
    if pts:
        fig, ax = plt.subplots(figsize=(6.4, 4.6))
        names = sorted({p[0] for p in pts})
        for k, n in enumerate(names):
            ps = [p for p in pts if p[0] == n]
            ax.plot([p[2] for p in ps], [p[3] for p in ps], "o", color=f"C{k}", label=n)
            for p in ps:
                ax.annotate(p[1], (p[2], p[3]), fontsize=6)
            noise = (res["scenes"].get(n, {}).get("errors") or {}).get("samples", {}).get("ref_noise_one")
            if noise:
                ax.axhline(noise, color=f"C{k}", ls="--", lw=0.8, label=f"{n}: reference noise")
        _finish_loglog(fig, ax, "model size (MB)", "test relMSE (indirect, samples; measured)", "Model size vs error", 7,
                       out_dir / "size_vs_error.png")
        files["model size vs error"] = "size_vs_error.png"
    o = res.get("optimizer_race")
    if o:
        fig, ax = plt.subplots(figsize=(6.4, 4.6))
        for k in ("adam", "lm"):
            c = o[k]["curve"]
            ax.plot([r["seconds"] for r in c[1:]], [r["val_relmse"] for r in c[1:]], "o-", ms=3, label=k)
        ax.axhline(o["target_val_relmse"], color="k", ls="--", lw=0.8, label="target")
        _finish_loglog(fig, ax, "training seconds", "validation relMSE", "LM vs Adam (same problem)", 8,
                       out_dir / "optimizer_race.png")
        files["LM vs Adam"] = "optimizer_race.png"
    return files


def target_summary(res: dict, b) -> list[str]:
    """One sentence per scene and target (``bench.target_*``): measured against the target, met or not."""
    lines = []
    for name, sc in res["scenes"].items():
        e = sc["errors"]
        s, im = e["samples"], e["images"]["hit_pixels"]
        lines.append(
            f"{name}: test indirect relMSE {s['measured']:.4f} on samples ({im['measured']:.4f} on full images, hit "
            f"pixels) vs target {e['target']:g}: {met_word(s['measured'], e['target'], 'met', 'NOT met')} as measured; "
            f"the reference's own noise is {s['ref_noise_one']:.4f} ({100 * s['ref_noise_one'] / max(s['measured'], 1e-30):.0f} % "
            f"of the measured error), est. true error {s['est_true']:.4f}.")
        r = sc["rates"]
        lines.append(
            f"{name}: grouped RRF evaluation {r['stage']['grouped']['gflops']['median']:.2f} GFLOP/s = "
            f"{100 * r['grouped_over_matmul']:.1f} % of jnp.dot ({r['matmul']['gflops']['median']:.1f} GFLOP/s; target "
            f"{100 * b.target_rate_fraction:.0f} %), {100 * r['grouped_over_dense_mlp']:.0f} % of the dense MLP of the same shapes "
            f"({r['dense_mlp']['gflops']['median']:.2f} GFLOP/s); per-pixel gather {100 * r['gather_over_matmul']:.2f} %. "
            f"Per CPU-second: grouped / jnp.dot {100 * r['cpu_time_ratios']['grouped_over_matmul']:.1f} %, grouped / dense MLP "
            f"{100 * r['cpu_time_ratios']['grouped_over_dense_mlp']:.0f} %, dense MLP / jnp.dot "
            f"{100 * r['cpu_time_ratios']['dense_mlp_over_matmul']:.1f} %.")
        q = sc["equal_quality"]
        f = q["fit"]
        lines.append(
            f"{name}: RRF frame {q['rrf_total_ms']['median']:.0f} ms at relMSE {q['rrf_relmse']:.4g} (full image; "
            f"{f['rrf_true_relmse']:.4g} after removing the reference's noise {f['reference_noise']:.2g}); path tracing needs "
            f"{f['spp']:.0f} spp = {f['seconds']:.2f} s at {1e3 * f['seconds_per_spp']:.1f} ms/spp: {q['speedup']:.1f}x "
            f"(aim {b.target_speedup:g}x; log-log interpolation on the raw ladder: {q['speedup_interpolated']:.1f}x, "
            f"{q['pt_at_rrf_error_interpolated']['how']}){_ladder_reach(f)}. The top 0.1 % of pixels carry "
            f"{100 * q['rrf_error_share_top_0.1pct_pixels']:.0f} % of the RRF's error; without the "
            f"{q['unlit_surface_pixels']} surface pixels the reference leaves black (seams, edges; "
            f"{q.get('unlit_surface_pixels_black_in_rrf', 0)} of them black in the RRF frame too): RRF relMSE "
            f"{q['rrf_relmse_kept']:.4g}, path tracing {q['fit_kept']['spp']:.0f} spp = {q['fit_kept']['seconds']:.2f} s: "
            f"{q['speedup_kept']:.1f}x.")
        u = sc.get("user_split")
        if u:
            lines.append(user_split_line(name, u))
        if sc.get("seams"):
            lines.append(seams_line(name, sc["seams"]))
        if sc.get("blend_cost"):
            lines.append(blend_cost_line(name, sc["blend_cost"]))
    return lines


def blend_cost_line(name: str, c: dict) -> str:
    """The leaf-blending cost target's sentence of one scene."""
    b, u = c["blended_ms"], c["unblended_ms"]
    return (f"{name}: leaf blending (width {c['width']:g}) costs the renderer's traversal + rrf {b['median']:.1f} ms "
            f"[{b['min']:.1f}-{b['max']:.1f}] against {u['median']:.1f} ms [{u['min']:.1f}-{u['max']:.1f}] without it "
            f"({c['frames']} frames in motion each, interleaved): {c['ratio']:.2f}x vs {c['target']:g}x "
            f"{'met' if c['target_met'] else 'NOT met'}.")


def _ladder_reach(fit: dict) -> str:
    """How far the equal-error fit reaches past the path tracer's ladder (absent in older records)."""
    if "ladder_top_spp" not in fit:
        return ""
    how = "brackets the RRF's error" if fit["bracketed"] else f"tops out at {fit['ladder_top_spp']} spp above the RRF's error"
    trust = "" if fit["trusted"] else f"; the fit reaches {fit['extrapolation_factor']:.1f}x past it, beyond 4x: not trusted"
    return f"; the ladder {how}{trust}"


def user_split_line(name: str, u: dict) -> str:
    """The user-like split's target sentence of one scene."""
    r, p = u["rrf_relmse"], u["pt_relmse"]
    rf, pf = u["rrf_flip"], u["pt_flip"]
    return (f"{name}: user-like split ({u['configs']} random light/camera/fov configurations, {u['width']}x{u['height']}, "
            f"reference {u['reference_spp']} spp): indirect relMSE RRF mean {r['mean']:.4g} / worst {r['worst']:.4g}, "
            f"{u['pt_spp']}-spp path tracing mean {p['mean']:.4g} / worst {p['worst']:.4g}: worst RRF <= worst PT "
            f"{'met' if u['relmse_target_met'] else 'NOT met'} (RRF <= PT in {u['configs_rrf_relmse_le_pt']} of "
            f"{u['configs']} configurations); indirect FLIP RRF mean {rf['mean']:.4g} / worst {rf['worst']:.4g}, PT mean "
            f"{pf['mean']:.4g} / worst {pf['worst']:.4g}: RRF / PT = {u['flip_ratio']:.2f} vs 0.7 "
            f"{'met' if u['flip_target_met'] else 'NOT met'} ({u['configs_rrf_flip_le_0.7pt']} of {u['configs']} "
            f"configurations at <= 0.7x); full-frame FLIP RRF {u['rrf_flip_full']['mean']:.4g}, PT {u['pt_flip_full']['mean']:.4g}"
            + (f"; the reference's own noise ~{u['reference_noise_est']['mean']:.2g} of the relMSE figures"
               if "reference_noise_est" in u else "")
            + (f"; direct light against the reference's direct: relMSE mean {u['rrf_direct_relmse']['mean']:.4g} / worst "
               f"{u['rrf_direct_relmse']['worst']:.4g} (<= the RRF's indirect relMSE in {u['configs_direct_le_rrf']} of "
               f"{u['configs']} configurations)" if "rrf_direct_relmse" in u else "")
            + ("; direct light by samples per pixel (render.direct_spp, environment_spp): " + ", ".join(
                f"{r['direct_spp']}" + (f" + {r['penumbra_spp']} in penumbrae" if r.get("penumbra_spp") else "")
                + f": relMSE {r['relmse_mean']:.3g} in {r['direct_ms']['median']:.1f} ms"
                + (f" (without portals {r['relmse_mean_no_portals']:.3g} in {r['direct_ms_no_portals']['median']:.1f} ms)"
                   if "relmse_mean_no_portals" in r else "")
                for r in u["direct_noise"]) if u.get("direct_noise") else "")
            + (f"; each configuration placed {pose_words(u)}" if u.get("poses") else "") + ".")


def pose_words(u: dict) -> str:
    """The user-like split's movable objects, their declared ranges and the poses drawn (results.json's
    ``user_split.movable`` and ``poses``), in words."""
    out = []
    for oid, r in u["movable"].items():
        drawn = "; ".join(f"{[round(v, 3) for v in p[oid]['translation']]} {p[oid]['angle']:.3g} deg" for p in u["poses"])
        out.append(f"{oid} uniformly in translation {r['translation']}, angle {r['angle']} deg (drawn: {drawn})")
    return ", ".join(out)
