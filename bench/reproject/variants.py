"""Search settings measured against the command's own on the timing case (``bench.variants``).

On the timing case's frames (rendered once by ``timing.run_timing``): per setting the PSNR of every
B-frame, whole and inside (``evaluation.evaluate_case``), its fail fraction and the pixels that ran the
extra-seed (or full-search) pass, then ``bench.variant_rounds`` interleaved rounds of the interval kernel
(all n - 1 B-frames up to the host), wall and process CPU ms per B-frame, all settings in one process.
A setting is a name and a mapping of ``reproject`` keys to values, applied over the command's section.
"""
from __future__ import annotations

import dataclasses
import os

import numpy as np

from bench.reproject.evaluation import evaluate_case, search_params
from frames.timing import summarize, time_calls
from report.timing import interleaved

BASE = "default"


def settings(reproject_cfg, variants) -> dict:
    """{name: SearchParams}: the command's own search as ``BASE``, then every variant (its keys over it)."""
    from reproject.checks import SearchFields, config_key

    keys = {config_key(f): f.name for f in dataclasses.fields(SearchFields)}
    out = {BASE: search_params(reproject_cfg)[0]}
    for name, over in dict(variants).items():
        if str(name) == BASE:
            raise ValueError(f"bench.variants: the name {BASE!r} is the command's own search")
        bad = sorted(set(dict(over)) - set(keys))
        if bad:
            raise ValueError(f"bench.variants.{name}: unknown reproject keys {bad}")
        out[str(name)] = search_params(reproject_cfg, **{keys[k]: v for k, v in dict(over).items()})[0]
    return out


def _kernel_task(arrs, n: int, params):
    """A task of report.timing.interleaved: one interval's B-frames to the host, (wall, cpu, extra pixels)."""
    import jax

    from reproject import kernel

    alphas = [k / n for k in range(1, n)]
    sf, sb = kernel.latest_scales(alphas)
    al = np.asarray(alphas, np.float32)

    def run(_round):
        box = {}

        def call():
            box["out"] = jax.device_get(kernel.interval_fn(*arrs, al, sf, sb, params))

        s, _ = time_calls(call, repeats=1, warmup=0)
        return 1e3 * s["median"] / (n - 1), 1e3 * s["cpu"]["median"] / (n - 1), [int(x) for x in box["out"].extra_count]

    return run


def measure_variants(frames, n: int, meta: dict, params: dict, rounds: int) -> dict:
    """{"meta": .., "settings": {name: {wall_ms, cpu_ms (summaries), alpha, psnr, psnr_inner, fail_fraction,
    extra_pixels}}} of ``params`` ({name: SearchParams}) on one case (``ground_truth.CaseFrames``)."""
    import jax.numpy as jnp

    from reproject.interpolate import check_pair

    quality = {name: evaluate_case(frames, n, p, ["bidirectional"], 1, False, meta) for name, p in params.items()}
    arrs = [jnp.asarray(x) for x in check_pair(frames.prev, frames.next)]
    load0 = os.getloadavg()
    times = interleaved({name: _kernel_task(arrs, n, p) for name, p in params.items()}, rounds)
    out = {"meta": {**meta, "n": n, "rounds": int(rounds), "loadavg_start": list(load0), "loadavg_end": list(os.getloadavg())},
           "settings": {}}
    for name in params:
        q = quality[name]
        out["settings"][name] = {
            "wall_ms": summarize([t[0] for t in times[name]]), "cpu_ms": summarize([t[1] for t in times[name]]),
            "alpha": [r["alpha"] for r in q], "psnr": [r["psnr"] for r in q], "psnr_inner": [r["psnr_inner"] for r in q],
            "fail_fraction": [r["fail_fraction"] for r in q], "extra_pixels": times[name][0][2]}
    return out


def variants_lines(res: dict) -> list[str]:
    """summary.md lines: per setting CPU and wall ms per B-frame (median [min-max]), PSNR per alpha, whole
    and inside, and the pixels of the extra-seed pass per B-frame."""
    rng = lambda s: f"{s['median']:.1f} [{s['min']:.1f}-{s['max']:.1f}]"  # noqa: E731
    dec = lambda xs, f="{:.2f}": " / ".join(f.format(x) for x in xs)  # noqa: E731
    m = res["meta"]
    lines = [f"### Search settings on the timing case ({m['width']}x{m['height']}, n = {m['n']}, {m['rounds']} interleaved "
             f"rounds, load {m['loadavg_start'][0]:.1f} -> {m['loadavg_end'][0]:.1f})", "",
             "| setting | CPU ms | wall ms | whole-frame PSNR dB | inside PSNR dB | extra-pass pixels |",
             "|---|---:|---:|---|---|---|"]
    for name, r in res["settings"].items():
        lines.append(f"| `{name}` | {rng(r['cpu_ms'])} | {rng(r['wall_ms'])} | {dec(r['psnr'])} | {dec(r['psnr_inner'])} | "
                     f"{dec(r['extra_pixels'], '{}')} |")
    return lines + [""]
