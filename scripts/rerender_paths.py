"""The B-frames' re-render both ways on a finished main job: one Mitsuba launch per interval against
moving the scene to each B-frame (``animate.one_launch``), interleaved, in one process.

``PYTHONPATH=$PWD .venv/bin/python scripts/rerender_paths.py RUN_DIR [--rounds R] [--out FILE]``

RUN_DIR is a main job's output (``runs/animate``): its metrics.json gives the scene, model and motion,
and every B-frame file its re-rendered pixels (the ``fail`` and ``rejected`` channels). Each interval's
B-frames are re-rendered as the sequence did (``sequence.run.RerenderFallback.many``, the scene left at
the interval's next I-frame first), both ways in alternating order, R rounds. Prints per path the
median ms per B-frame (whole call; of it the tracing and the shared rrf stage) and the largest image
difference between the paths; then the cost of tracing three frames: ``renderer.trace_subset`` per frame
(moving the scene first) and ``renderer.trace_subsets_at`` for 1, 600, 6000 and 12000 pixels a frame,
back to back and each after a full frame rendered.
Writes the raw numbers as JSON to ``--out``.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def _setup(run_dir: Path):
    from rrf.realtime.runs import load_run
    from rrf.scene.backend import init_mitsuba
    from rrf.scene.motion import object_pivot
    from sequence.main_job import main_motion
    from sequence.run import plan_sequence

    m = json.loads((run_dir / "metrics.json").read_text())
    cfg = m["config"]
    init_mitsuba(cfg["backend"]["variant"], cfg["backend"]["threads"])
    scene, model, _ = load_run(m["model_dir"])
    motion = main_motion(scene, cfg)
    plan = plan_sequence(int(cfg["animate"]["frames"]), int(m["n"]), int(cfg["animate"]["reference_every"]))
    return scene, model, motion, object_pivot(scene, motion.object_id), plan


def _masks(run_dir: Path, a: int, n: int) -> tuple[list, list]:
    """The re-rendered pixels (H, W) of the B-frames between I-frames a and a + n, and their alphas."""
    from frames.exr import read_frame

    masks, alphas = [], []
    for k in range(1, n):
        ch = read_frame(run_dir / "frames" / f"frame_{a + k:04d}.exr")
        m = (ch["fail"] > 0) | (ch["rejected"] > 0)
        if m.any():
            masks.append(m)
            alphas.append(k / n)
    return masks, alphas


def _interval_rounds(run_dir, scene, model, motion, pivot, plan, rounds: int) -> dict:
    from rrf.scene.motion import apply_state, state_at
    from sequence.run import RerenderFallback

    out = {"one_launch": [], "per_frame": []}
    diff = 0.0
    intervals = [(a, b, *_masks(run_dir, a, plan.n)) for a, b in zip(plan.i_frames[:-1], plan.i_frames[1:])]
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


def _fixed_cost(scene, model, motion, pivot, rounds: int) -> dict:
    """ms of tracing three frames' subsets: per frame (scene moved, trace_subset) and in one launch,
    each call right after the last (``back_to_back``) or after a full frame rendered (``after_render``,
    as in the sequence, where the next I-frame is rendered before an interval's B-frames)."""
    from rrf.realtime.renderer import render_frame, trace_subset, trace_subsets_at
    from rrf.scene.motion import apply_state, state_at

    rng = np.random.default_rng(0)
    total = motion.width * motion.height
    sts = [state_at(motion, u, pivot) for u in (0.3, 0.32, 0.34)]
    states = [(s.camera, s.light, s.poses) for s in sts]
    after = state_at(motion, 0.36, pivot)
    out = {}
    for npx in (1, 600, 6000, 12000):
        px = [np.sort(rng.choice(total, min(npx, total), replace=False)) for _ in sts]
        trace_subsets_at(scene, model, states, px)
        res = {f"{path}_{pre}": [] for pre in ("back_to_back", "after_render") for path in ("per_frame", "one_launch")}
        for r in range(rounds):
            for key in (list(res) if r % 2 == 0 else list(res)[::-1]):
                apply_state(scene, after)
                if key.endswith("after_render"):
                    render_frame(scene, model, after.camera, after.light[None])
                t0 = time.perf_counter()
                if key.startswith("per_frame"):
                    for s, p in zip(sts, px):
                        apply_state(scene, s)
                        trace_subset(scene, model, s.camera, s.light[None], pixels=p)
                else:
                    trace_subsets_at(scene, model, states, px)
                res[key].append(1e3 * (time.perf_counter() - t0))
        out[npx] = res
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    from rrf.realtime.renderer import warm_up
    from rrf.scene.motion import apply_state, state_at

    run_dir = Path(args.run_dir)
    scene, model, motion, pivot, plan = _setup(run_dir)
    s0 = state_at(motion, 0.0, pivot)
    apply_state(scene, s0)
    warm_up(scene, model, s0.camera, s0.light[None])
    rounds = _interval_rounds(run_dir, scene, model, motion, pivot, plan, 1)  # warms the one launch, untimed
    rounds = _interval_rounds(run_dir, scene, model, motion, pivot, plan, args.rounds)
    fixed = _fixed_cost(scene, model, motion, pivot, max(10, 3 * args.rounds))
    med = lambda xs: float(np.median(xs))  # noqa: E731
    print("| path | ms per B-frame | of it: trace | shared rrf stage | pixels per B-frame |\n|---|---:|---:|---:|---:|")
    for path in ("per_frame", "one_launch"):
        rs = rounds[path]
        print(f"| {path} | {med([r['ms_per_bframe'] for r in rs]):.2f} | {med([r['trace_ms'] for r in rs]):.2f} | "
              f"{med([r['shared_rrf_ms'] for r in rs]):.2f} | {med([p for r in rs for p in r['pixels']]):.0f} |")
    print(f"largest image difference between the paths: {rounds['max_abs_image_difference']:.3g}")
    print("\n| pixels a frame | back to back: 3 frames traced per frame, ms | in one launch | after a full render: per frame "
          "| in one launch |\n|---:|---:|---:|---:|---:|")
    for npx, res in fixed.items():
        print(f"| {npx} | " + " | ".join(f"{med(res[f'{p}_{pre}']):.2f}" for pre in ("back_to_back", "after_render")
                                         for p in ("per_frame", "one_launch")) + " |")
    if args.out:
        Path(args.out).write_text(json.dumps({"intervals": rounds, "fixed_cost": {str(k): v for k, v in fixed.items()}}))


if __name__ == "__main__":
    main()
