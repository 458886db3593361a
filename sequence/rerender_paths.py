"""The B-frames' re-render both ways on the main job's own intervals (``animate.rerender_rounds``): one
Mitsuba launch per interval against moving the scene to each B-frame (``animate.one_launch``),
interleaved, in the process that rendered the sequence; metrics.json ``rerender_paths``, report.md.

Each interval's re-rendered pixels are read back from its B-frame files (the ``fail`` and ``rejected``
channels) and re-rendered as the sequence did (``sequence.run.RerenderFallback.many``, the scene left at
the interval's next I-frame first), both ways in alternating order; per path ms per B-frame (whole call;
of it the tracing and the shared rrf stage) and the largest image difference between the paths. Then
the cost of tracing three frames: ``renderer.trace_subset`` per frame (moving the scene first) against
``renderer.trace_subsets_at`` for 1, 600, 6000 and 12000 pixels a frame, back to back and each after a
full frame rendered (as in the sequence). Times are wall ms.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

PIXEL_COUNTS = (1, 600, 6000, 12000)


def _masks(frames_dir: Path, a: int, n: int) -> tuple[list, list]:
    """The re-rendered pixels (H, W) of the B-frames between I-frames a and a + n, and their alphas."""
    from frames.exr import read_frame

    masks, alphas = [], []
    for k in range(1, n):
        ch = read_frame(frames_dir / f"frame_{a + k:04d}.exr")
        m = (ch["fail"] > 0) | (ch["rejected"] > 0)
        if m.any():
            masks.append(m)
            alphas.append(k / n)
    return masks, alphas


def interval_rounds(frames_dir: Path, scene, model, motion, pivot, plan, rounds: int) -> dict:
    """{"one_launch": [..], "per_frame": [..] (one record per interval and round), "max_abs_image_difference"}."""
    from rrf.scene.motion import apply_state, state_at
    from sequence.run import RerenderFallback

    out = {"one_launch": [], "per_frame": []}
    diff = 0.0
    intervals = [(a, b, *_masks(frames_dir, a, plan.n)) for a, b in zip(plan.i_frames[:-1], plan.i_frames[1:])]
    for r in range(rounds):
        for a, b, masks, alphas in intervals:
            if not masks:
                continue
            imgs = {}
            for one in ((True, False) if (r + a) % 2 == 0 else (False, True)):
                apply_state(scene, state_at(motion, float(plan.times[b]), pivot))  # as after I-frame b
                calls = []
                fb = RerenderFallback(scene, model, motion, pivot, float(plan.times[a]), float(plan.times[b]), calls, one)
                t0 = time.perf_counter()
                imgs[one], _ = fb.many(masks, alphas)
                wall = 1e3 * (time.perf_counter() - t0)
                out["one_launch" if one else "per_frame"].append({
                    "ms_per_bframe": wall / len(masks), "pixels": [c["pixels"] for c in calls],
                    "trace_ms": float(np.mean([c["stages_ms"]["trace_ms"] for c in calls])),
                    "shared_rrf_ms": float(np.mean([c["stages_ms"]["shared_rrf_ms"] for c in calls]))})
            diff = max(diff, max(float(np.abs(x - y).max()) for x, y in zip(imgs[True], imgs[False])))
    return {**out, "max_abs_image_difference": diff}


def fixed_cost(scene, model, motion, pivot, rounds: int) -> dict:
    """{pixels a frame: {"<path>_<back_to_back|after_render>": [ms]}} of tracing three frames' subsets,
    the four ways as interleaved rounds (report.timing.interleaved, its warm-up round compiling each)."""
    from report.timing import interleaved
    from rrf.realtime.renderer import render_frame, trace_subset, trace_subsets_at
    from rrf.scene.motion import apply_state, state_at

    rng = np.random.default_rng(0)
    total = motion.width * motion.height
    sts = [state_at(motion, u, pivot) for u in (0.3, 0.32, 0.34)]
    states = [(s.camera, s.light, s.poses) for s in sts]
    after = state_at(motion, 0.36, pivot)

    def task(path: str, pre: str, px: list):
        def run(_round) -> float:
            apply_state(scene, after)
            if pre == "after_render":
                render_frame(scene, model, after.camera, after.light[None])
            t0 = time.perf_counter()
            if path == "per_frame":
                for s, p in zip(sts, px):
                    apply_state(scene, s)
                    trace_subset(scene, model, s.camera, s.light[None], pixels=p)
            else:
                trace_subsets_at(scene, model, states, px)
            return 1e3 * (time.perf_counter() - t0)
        return run

    out = {}
    for npx in PIXEL_COUNTS:
        px = [np.sort(rng.choice(total, min(npx, total), replace=False)) for _ in sts]
        out[npx] = interleaved({f"{path}_{pre}": task(path, pre, px) for pre in ("back_to_back", "after_render")
                                for path in ("per_frame", "one_launch")}, rounds)
    return out


def measure(frames_dir: Path, scene, model, motion, pivot, plan, rounds: int) -> dict:
    """metrics.json's ``rerender_paths``: one untimed round (warms the one launch), ``rounds`` timed ones,
    then the fixed cost (max(10, 3 rounds) rounds); leaves the scene at the motion's start."""
    from rrf.scene.motion import apply_state, state_at

    interval_rounds(frames_dir, scene, model, motion, pivot, plan, 1)
    res = {"rounds": int(rounds), "intervals": interval_rounds(frames_dir, scene, model, motion, pivot, plan, rounds),
           "fixed_cost": {str(k): v for k, v in fixed_cost(scene, model, motion, pivot, max(10, 3 * rounds)).items()}}
    apply_state(scene, state_at(motion, 0.0, pivot))
    return res


def report_lines(summary: dict) -> list[str]:
    """report.md's section of ``summary["rerender_paths"]`` (none without it): medians."""
    res = summary.get("rerender_paths")
    if not res:
        return []
    med = lambda xs: float(np.median(xs)) if len(xs) else float("nan")  # noqa: E731
    lines = [f"## Re-render paths ({res['rounds']} interleaved rounds on this run's intervals, wall ms)", "",
             "| path | ms per B-frame | of it: trace | shared rrf stage | pixels per B-frame |", "|---|---:|---:|---:|---:|"]
    for path in ("per_frame", "one_launch"):
        rs = res["intervals"][path]
        lines.append(f"| {path} | {med([r['ms_per_bframe'] for r in rs]):.2f} | {med([r['trace_ms'] for r in rs]):.2f} | "
                     f"{med([r['shared_rrf_ms'] for r in rs]):.2f} | {med([p for r in rs for p in r['pixels']]):.0f} |")
    lines += ["", f"Largest image difference between the paths: {res['intervals']['max_abs_image_difference']:.3g}.", "",
              "| pixels a frame | back to back: 3 frames traced per frame | in one launch | after a full render: per frame "
              "| in one launch |", "|---:|---:|---:|---:|---:|"]
    for npx, r in res["fixed_cost"].items():
        lines.append(f"| {npx} | " + " | ".join(f"{med(r[f'{p}_{pre}']):.2f}" for pre in ("back_to_back", "after_render")
                                                for p in ("per_frame", "one_launch")) + " |")
    return lines + [""]
