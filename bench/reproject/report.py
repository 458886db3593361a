"""Summaries, targets and the Markdown summary (summary.md) of the reprojection benchmark."""
from __future__ import annotations

import statistics

from report.summary import mean_defined
from report.tables import opt


def case_summary(rows: list[dict]) -> list[dict]:
    """One record per (scenario, speed, n): per method the mean and min PSNR over k, mean FLIP,
    fail fraction and ms (median over k of the per-frame medians)."""
    key = lambda r: (r.get("scene"), r["scenario"], r["speed"], r["n"])
    keys = list(dict.fromkeys(key(r) for r in rows))
    out = []
    for kk in keys:
        _, sc, sp, n = kk
        rs = [r for r in rows if key(r) == kk]
        rec = {"scenario": sc, "speed": sp, "n": n, "max_px": rs[0]["max_px"], "methods": {}}
        if "scene" in rs[0]:
            rec["scene"] = rs[0]["scene"]
        for m in dict.fromkeys(r["method"] for r in rs):
            mr = [r for r in rs if r["method"] == m]
            rec["methods"][m] = {
                "psnr": mean_defined([r["psnr"] for r in mr]), "psnr_min": min(r["psnr"] for r in mr),
                "psnr_off_edges": mean_defined([r.get("psnr_off_edges") for r in mr]), "psnr_inner": mean_defined([r.get("psnr_inner") for r in mr]),
                "edge_error_share": mean_defined([r.get("edge_error_share") for r in mr]),
                "border_error_share": mean_defined([r.get("border_error_share") for r in mr]),
                "fail_fraction_inner": mean_defined([r.get("fail_fraction_inner") for r in mr]),
                "flip": mean_defined([r.get("flip") for r in mr]), "fail_fraction": mean_defined([r["fail_fraction"] for r in mr]),
                "fail_fraction_max": max(r["fail_fraction"] for r in mr),
                "ms": float(statistics.median([r["ms"] for r in mr])), "ms_min": min(r["ms_min"] for r in mr),
                "ms_max": max(r["ms_max"] for r in mr),
            }
        out.append(rec)
    return out


def check_targets(rows: list[dict], timing: dict | None, speed: str = "moderate", n: int = 4, label: str = "",
                  method: str = "bidirectional") -> list[dict]:
    """The B-frame targets (reported, not asserted) on the diffuse scenarios at ``speed``, ``n``: PSNR, fail
    fraction, the margin over the baselines and, with ``timing``, the cost against an I-frame and a reference."""
    out = []
    for sc in dict.fromkeys(r["scenario"] for r in rows):
        rs = [r for r in rows if r["scenario"] == sc and r["speed"] == speed and r["n"] == n]
        if not rs:
            continue
        by = lambda m: [r for r in rs if r["method"] == m]
        ours = by(method)
        if not ours:
            continue
        tag = f"{label}{sc}/{speed} ({ours[0]['max_px']:.1f} px), n={n}"
        worst = min(r["psnr"] for r in ours)
        inner = [r.get("psnr_inner") for r in ours]
        out.append({"case": tag, "target": "PSNR >= 40 dB at every alpha", "value": worst,
                    "unit": "dB (min over alpha; off edges and border: " + "/".join(opt(v, "{:.1f}") for v in inner) + ")",
                    "met": worst >= 40.0, "per_alpha": [round(r["psnr"], 3) for r in ours]})
        ff = max(r["fail_fraction"] for r in ours)
        out.append({"case": tag, "target": "fail fraction <= 0.5%", "value": 100 * ff, "unit": "% (max over alpha)", "met": ff <= 0.005})
        mean_ours = mean_defined([r["psnr"] for r in ours])
        for m, need, what in (("reverse", 3.0, "one-directional (reverse reprojection)"), ("minterpolate", 6.0, "ffmpeg minterpolate")):
            other = by(m)
            if other:
                gap = min(a["psnr"] - o["psnr"] for a, o in zip(ours, other))
                inside = mean_defined([r.get("psnr_inner") for r in ours]) - mean_defined([o.get("psnr_inner") for o in other]) \
                    if all(r.get("psnr_inner") is not None for r in ours + other) else None
                out.append({"case": tag, "target": f">= {need:g} dB above {what}", "value": gap,
                            "unit": f"dB (min over alpha; mean {mean_ours - mean_defined([o['psnr'] for o in other]):+.2f}, "
                                    f"inside {opt(inside, '{:+.2f}')})",
                            "met": gap >= need})
    if timing:
        S = f"{timing['width']}x{timing['height']}"
        for limit in (0.10, 0.05):  # at most 10 % (aim 5 %)
            out.append({"case": f"timing {S}", "target": f"B-frame <= {100 * limit:.0f}% of an RRF I-frame",
                        "value": 100 * timing["ratio_vs_rrf"],
                        "unit": f"% ({timing['bframe_ms']:.1f} / {timing['rrf_iframe_ms']:.1f} ms)",
                        "met": timing["ratio_vs_rrf"] <= limit})
        out.append({"case": f"timing {S}", "target": f"B-frame <= 0.1% of a path-traced reference ({timing['reference_spp']} spp)",
                    "value": 100 * timing["ratio_vs_reference"],
                    "unit": f"% ({timing['bframe_ms']:.1f} ms / {timing['reference_ms'] / 1e3:.1f} s)",
                    "met": timing["ratio_vs_reference"] <= 0.001})
    return out


def case_table(cases: list[dict], methods: list[str]) -> list[str]:
    """Markdown rows: per scenario / speed / n the mean PSNR per method over alpha (ours: min in
    brackets), ours off geometric edges and inside (off edges and the screen-border band), the share
    of our squared error on edges + border band, FLIP, fail fraction (whole / inside) and ms."""
    head = (["scenario", "speed", "max px", "n"] + [f"PSNR {m}" for m in methods]
            + ["ours off edges", "ours inside", "err on edges+border", "FLIP ours", "fail % ours (inside)", "ms ours"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c in cases:
        M = c["methods"]
        cells = [c["scenario"], c["speed"], f"{c['max_px']:.1f}", str(c["n"])]
        for m in methods:
            if m not in M:
                cells.append("-")
            elif m == "bidirectional":
                cells.append(f"**{M[m]['psnr']:.2f}** ({M[m]['psnr_min']:.2f})")
            else:
                cells.append(f"{M[m]['psnr']:.2f}")
        o = M.get("bidirectional")
        if o:
            share = (o.get("edge_error_share") or 0.0) + (o.get("border_error_share") or 0.0)
            cells += [opt(o.get("psnr_off_edges")), opt(o.get("psnr_inner")), f"{100 * share:.0f}%", opt(o.get("flip"), "{:.4f}"),
                      f"{100 * o['fail_fraction']:.3f} ({opt(None if o.get('fail_fraction_inner') is None else 100 * o['fail_fraction_inner'], '{:.3f}')})",
                      f"{o['ms']:.1f} [{o['ms_min']:.1f}-{o['ms_max']:.1f}]"]
        else:
            cells += ["-"] * 6
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _cases_section(result: dict, methods: list[str]) -> list[str]:
    """The header (what was measured and how) and the table of every case."""
    cases = result["summary"]
    info = result["info"]
    lines = [f"# Reprojection benchmark: {info['scene']} {info['width']}x{info['height']}",
             "",
             f"Backend {info['backend']} (JAX {info['jax_backend']}); model {info['model_dir']} "
             f"({info['num_partitions']} partitions, {info['num_params']} parameters); ground truth: the RRF renderer "
             f"at t + alpha; PSNR dB (sRGB, clamped), mean over alpha = k/n (min in brackets for ours); "
             f"ms: median per B-frame over {info['repeats']} runs after a warm-up [min-max] on {info.get('cpu_count')} CPU "
             f"cores shared with other jobs (load average {info.get('loadavg_start', [0])[0]:.1f} at the start, "
             f"{info.get('loadavg_end', [0])[0]:.1f} at the end). Diagnostics of ours: "
             f"PSNR off geometric edges (pixels next to an object, depth or crease discontinuity of the ground truth's "
             f"G-buffer: aliased steps of a one-sample-per-pixel renderer) and inside (also off a screen-border band as "
             f"wide as the max displacement + 1 px, where content enters or leaves the screen); the share of the squared "
             f"error on edges + border band; fail fraction of the whole frame and inside the band.",
             ""]
    lines += case_table(cases, methods)
    ms_line = ", ".join(f"{m} {mean_defined([c['methods'][m]['ms'] for c in cases if m in c['methods'] and c['scenario'] != 'light']):.1f}"
                        for m in methods if any(m in c["methods"] for c in cases))
    lines += ["", f"Median ms per B-frame by method (over cases): {ms_line}.", ""]
    return lines


def _per_alpha_section(result: dict, methods: list[str]) -> list[str]:
    """Per-alpha rows of the target cases (``target_speed``, ``target_n``)."""
    rows = result["rows"]
    lines = []
    tgt = [r for r in rows if r["speed"] == result["target_speed"] and r["n"] == result["target_n"]]
    if tgt:
        lines += [f"## Per alpha, {result['target_speed']} motion, n = {result['target_n']}", "",
                  "| scenario | alpha | " + " | ".join(f"PSNR {m}" for m in methods) + " | FLIP ours | fail % ours | ms ours |",
                  "|" + "---|" * (len(methods) + 5)]
        for sc in dict.fromkeys(r["scenario"] for r in tgt):
            for k in sorted({r["k"] for r in tgt if r["scenario"] == sc}):
                rk = {r["method"]: r for r in tgt if r["scenario"] == sc and r["k"] == k}
                o = rk.get("bidirectional")
                lines.append("| " + " | ".join([sc, f"{k}/{result['target_n']}"] + [opt(rk[m]["psnr"]) if m in rk else "-" for m in methods]
                             + [opt(o and o.get("flip"), "{:.4f}"), opt(o and 100 * o["fail_fraction"], "{:.3f}"),
                                opt(o and o["ms"], "{:.1f}")]) + " |")
        lines.append("")
    return lines


def _aa_section(result: dict, methods: list[str]) -> list[str]:
    """The cases again on anti-aliased frames."""
    if not result.get("aa_rows"):
        return []
    lines = [f"## Anti-aliased frames (colour {result['config']['bench']['aa_supersample']}x"
              f"{result['config']['bench']['aa_supersample']} supersampled, G-buffer and flows at pixel centres)", ""]
    lines += case_table(result["aa_summary"], [m for m in methods if any(m in c["methods"] for c in result["aa_summary"])])
    lines.append("")
    return lines


def _ablation_section(result: dict, methods: list[str]) -> list[str]:
    """The initialisation ablation: every on/off combination of the seeds."""
    if not result.get("ablation"):
        return []
    lines = []
    ab = result["ablation"]
    lines += [f"## Initialisation ablation ({ab[0]['scenario']}/{ab[0]['speed']}, {ab[0]['max_px']:.1f} px)", "",
              "| n | seeds | PSNR mean | PSNR min | fail % mean | ms |", "|---|---|---|---|---|---|"]
    for n in dict.fromkeys(r["n"] for r in ab):
        for v in dict.fromkeys(r["variant"] for r in ab):
            rs = [r for r in ab if r["n"] == n and r["variant"] == v]
            lines.append(f"| {n} | {v} | {mean_defined([r['psnr'] for r in rs]):.2f} | {min(r['psnr'] for r in rs):.2f} | "
                         f"{100 * mean_defined([r['fail_fraction'] for r in rs]):.3f} | "
                         f"{statistics.median([r['ms'] for r in rs]):.1f} |")
    lines.append("")
    return lines


def _glossy_section(result: dict, methods: list[str]) -> list[str]:
    """The known limitation: glossy highlights under a moving light."""
    if not result.get("glossy"):
        return []
    lines = []
    gl = case_summary(result["glossy"])
    gm = list(dict.fromkeys(r["method"] for r in result["glossy"]))
    names = result["glossy"][0].get("glossy_objects", "")
    lines += ["## Known limitation: glossy highlights under a moving light (camera fixed)", "",
              f"PSNR over the whole frame / over the pixels of the objects that are glossy in the glossy scene ({names}).", "",
              "| scene | light move | n | " + " | ".join(f"PSNR {m}" for m in gm) + " | fail % ours |",
              "|" + "---|" * (len(gm) + 4)]
    for c in gl:
        M = c["methods"]
        rs = [r for r in result["glossy"] if r.get("scene") == c.get("scene")]
        go = lambda m: mean_defined([r.get("psnr_glossy_objects") for r in rs if r["method"] == m])
        lines.append("| " + " | ".join([c.get("scene", ""), c["speed"], str(c["n"])] +
                                       [f"{M[m]['psnr']:.2f} / {opt(go(m))}" if m in M else "-" for m in gm] +
                                       [opt(100 * M["bidirectional"]["fail_fraction"], "{:.3f}")]) + " |")
    if len(gl) == 2:
        rs0 = [r for r in result["glossy"] if r.get("scene") == gl[0].get("scene") and r["method"] == "bidirectional"]
        rs1 = [r for r in result["glossy"] if r.get("scene") == gl[1].get("scene") and r["method"] == "bidirectional"]
        d = gl[0]["methods"]["bidirectional"]["psnr"] - gl[1]["methods"]["bidirectional"]["psnr"]
        dg = mean_defined([r["psnr_glossy_objects"] for r in rs0]) - mean_defined([r["psnr_glossy_objects"] for r in rs1])
        lines += ["", f"PSNR drop of ours from {gl[0].get('scene')} to {gl[1].get('scene')}: {d:.2f} dB over the frame, "
                      f"{dg:.2f} dB on {names} (triplets: glossy/triplet.png, glossy/{gl[0].get('scene')}_triplet.png)."]
    lines.append("")
    return lines


def _timing_section(result: dict, methods: list[str]) -> list[str]:
    """One B-frame against an RRF I-frame and a path-traced reference, and the memory limit."""
    if not result.get("timing"):
        return []
    lines = []
    t = result["timing"]
    lines += [f"## Timing at {t['width']}x{t['height']} (same run)", "",
              "| what | ms (median) | min | max |", "|---|---|---|---|",
              f"| B-frame (bidirectional, n={t['n']}, {t['max_px']:.1f} px) | {t['bframe_ms']:.2f} | {t['bframe_ms_min']:.2f} | {t['bframe_ms_max']:.2f} |",
              f"| RRF I-frame (render_timed total, {t['rrf_repeats']} runs) | {t['rrf_iframe_ms']:.1f} | "
              f"{t['rrf_iframe_stats_ms']['total']['min']:.1f} | {t['rrf_iframe_stats_ms']['total']['max']:.1f} |",
              f"| path-traced reference ({t['reference_spp']} spp, {t['reference_runs']} run(s)) | {t['reference_ms']:.0f} | "
              f"{t['reference_ms_min']:.0f} | {t['reference_ms_max']:.0f} |",
              "", f"B-frame / I-frame = {100 * t['ratio_vs_rrf']:.2f}%; B-frame / reference = {100 * t['ratio_vs_reference']:.4f}%.", ""]
    if t.get("memory_limit"):
        lines += _memory_limit_lines(t)
    if t.get("variants"):
        from bench.reproject.variants import variants_lines

        lines += variants_lines(t["variants"])
    return lines


def _memory_limit_lines(t: dict) -> list[str]:
    """The B-frame against its memory floor (bytes it must touch / copy bandwidth)."""
    lines = []
    m = t["memory_limit"]
    row = lambda name, v: (f"| {name} | {v['wall']['median']:.2f} | {v['wall']['min']:.2f} | {v['wall']['max']:.2f} | "
                           f"{v['cpu']['median']:.2f} |")
    lines += [f"### Memory limit at {t['width']}x{t['height']} (same run)", "",
              f"A B-frame must touch {m['bytes'] / 1e6:.2f} MB (both I-frames' colour, depth and flow read once, "
              f"colour and fail mask written). Copy bandwidth now: {m['bandwidth_gb_s']['numpy_copyto']:.1f} GB/s "
              f"(numpy copyto), {m['bandwidth_gb_s']['jax_x_plus_0']:.1f} GB/s (jitted x + 0), so the floor is "
              f"{m['floor_ms']['numpy_copyto']:.2f} ms ({m['floor_ms']['jax_x_plus_0']:.2f} ms).", "",
              "| per B-frame | wall ms (median) | min | max | CPU ms |", "|---|---|---|---|---|",
              row(f"dense kernel (one call per frame; before), {m['ratio_to_floor']['dense']:.0f}x the floor", m["dense"]),
              row(f"interval kernel (one call per interval; after), {m['ratio_to_floor']['interval']:.0f}x the floor", m["interval"])]
    lines += [row(f"stage: {k}", v) for k, v in m["stages_ms"].items()] + [""]
    return lines


def _targets_section(result: dict, methods: list[str]) -> list[str]:
    """The targets, reported, not asserted."""
    if not result.get("targets"):
        return []
    lines = ["## Targets (reported, not asserted)", "", "| case | target | value | met |", "|---|---|---|---|"]
    for t in result["targets"]:
        lines.append(f"| {t['case']} | {t['target']} | {t['value']:.3f} {t['unit']} | {'yes' if t['met'] else '**no**'} |")
    lines.append("")
    return lines


def markdown_summary(result: dict) -> str:
    """summary.md of a results record: every section whose part ran."""
    methods = list(dict.fromkeys(r["method"] for r in result["rows"]))
    lines = []
    for section in (_cases_section, _per_alpha_section, _aa_section, _ablation_section, _glossy_section,
                    _timing_section, _targets_section):
        lines += section(result, methods)
    return "\n".join(lines)
