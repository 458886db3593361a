"""The coarse-to-fine start (``reproject.coarse_levels``) on the reprojection benchmark's timing case.

``PYTHONPATH=$PWD .venv/bin/python scripts/coarse_rounds.py [bench_reproject overrides] [--rounds R] [--out FILE]``

Renders the timing case once (bench.timing_scenario / timing_speed / timing_n at bench.timing_size, the
benchmark's own calibration, model and ground truth), then for the default search and every
k = 1, 2, 3 x 1, 2 finishing iterations: whole-frame and inside PSNR of each B-frame (the benchmark's
``evaluate_case``), and the interval kernel's wall and process CPU ms per B-frame (all n - 1 frames up to
the host, / (n - 1)) in interleaved rounds, all settings in one process. Prints a Markdown table
(median [min-max]) and writes the raw numbers as JSON to ``--out``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys

LEVELS, FINISH = (1, 2, 3), (1, 2)


def _settings() -> dict:
    out = {"default": {}}
    for k in LEVELS:
        for m in FINISH:
            out[f"coarse_levels={k} coarse_finish_iterations={m}"] = {"coarse_levels": k, "coarse_finish_iterations": m}
    return out


def _timing_frames(cfg):
    """(CaseFrames, meta) of the timing case at bench.timing_size (bench.reproject.timing.run_timing's)."""
    from bench.reproject.ground_truth import case_frames
    from bench.reproject.motions import calibrate, rest_pivot, scenario_motion
    from rrf.realtime.from_config import init_backend, load_scene_from_config, obtain_model

    init_backend(cfg)
    b = cfg.bench
    scene = load_scene_from_config(cfg.scene)
    model, _, _ = obtain_model(cfg, scene)
    S, W = int(b.timing_size), int(cfg.camera.width)
    target = float(b.speeds[b.timing_speed]) * W / float(b.speed_reference_width)
    s, _ = calibrate(scene, b.timing_scenario, target, W, int(cfg.camera.height), int(b.calibrate_steps),
                     float(b.calibrate_tolerance), camera_offset=list(b.camera_offset))
    motion = scenario_motion(scene, b.timing_scenario, s, S, S, camera_offset=list(b.camera_offset))
    fr = case_frames(scene, model, motion, [int(b.timing_n)], rest_pivot(scene, motion.object_id))
    return fr, {"scenario": b.timing_scenario, "speed": b.timing_speed, "amplitude": s, "width": S, "height": S}


def _kernel_task(arrs, n: int, params):
    """A task of report.timing.interleaved: one interval's B-frames to the host, (wall, cpu) ms per B-frame."""
    import jax
    import numpy as np

    from frames.timing import time_calls
    from reproject import kernel

    alphas = [k / n for k in range(1, n)]
    sf, sb = kernel.latest_scales(alphas)
    al = np.asarray(alphas, np.float32)

    def run(_round):  # one timed call per round (the rounds' warm-up is report.timing.interleaved's)
        s, _ = time_calls(lambda: jax.device_get(kernel.interval_fn(*arrs, al, sf, sb, params)), repeats=1, warmup=0)
        return 1e3 * s["median"] / (n - 1), 1e3 * s["cpu"]["median"] / (n - 1)

    return run


def measure(cfg, rounds: int) -> dict:
    import jax.numpy as jnp

    from bench.reproject.evaluation import evaluate_case, search_params
    from frames.timing import summarize
    from report.timing import interleaved
    from reproject.interpolate import check_pair

    fr, meta = _timing_frames(cfg)
    n = int(cfg.bench.timing_n)
    params = {name: search_params(cfg.reproject, **kw)[0] for name, kw in _settings().items()}
    quality = {name: evaluate_case(fr, n, p, ["bidirectional"], 1, False, meta) for name, p in params.items()}
    arrs = [jnp.asarray(x) for x in check_pair(fr.prev, fr.next)]
    load0 = os.getloadavg()
    times = interleaved({name: _kernel_task(arrs, n, p) for name, p in params.items()}, rounds)
    out = {"meta": {**meta, "n": n, "rounds": rounds, "loadavg_start": list(load0), "loadavg_end": list(os.getloadavg())},
           "settings": {}}
    for name in params:
        out["settings"][name] = {
            "wall_ms": summarize([t[0] for t in times[name]]), "cpu_ms": summarize([t[1] for t in times[name]]),
            "alpha": [r["alpha"] for r in quality[name]], "psnr": [r["psnr"] for r in quality[name]],
            "psnr_inner": [r["psnr_inner"] for r in quality[name]],
            "fail_fraction": [r["fail_fraction"] for r in quality[name]]}
    return out


def table(res: dict) -> str:
    """Markdown: per setting CPU and wall ms per B-frame (median [min-max]), PSNR per alpha, whole and inside."""
    rng = lambda s: f"{s['median']:.1f} [{s['min']:.1f}-{s['max']:.1f}]"  # noqa: E731
    lines = ["| setting | CPU ms | wall ms | whole-frame PSNR dB | inside PSNR dB |", "|---|---:|---:|---|---|"]
    for name, r in res["settings"].items():
        lines.append(f"| `{name}` | {rng(r['cpu_ms'])} | {rng(r['wall_ms'])} | "
                     + " / ".join(f"{x:.2f}" for x in r["psnr"]) + " | " + " / ".join(f"{x:.2f}" for x in r["psnr_inner"]) + " |")
    return "\n".join(lines)


def main(argv) -> int:
    from frames.allocator import restart_with_tunables

    restart_with_tunables()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--out", default="runs/coarse_rounds.json")
    args, overrides = ap.parse_known_args(argv)
    from experiments.common import compose_jobs

    from omegaconf import open_dict

    cfg = compose_jobs("bench_reproject", overrides)[0]
    with open_dict(cfg):
        cfg.pop("hydra", None)  # a composed job's own section, unresolvable outside a Hydra run
    res = measure(cfg, args.rounds)
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(res, f, indent=1)
    print(table(res))
    print(f"load average {res['meta']['loadavg_start']} -> {res['meta']['loadavg_end']}; wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
