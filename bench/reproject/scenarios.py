"""The scenario cases of the reprojection benchmark (scenario x speed x n) and the initialisation
ablation on one of them.

Each case runs at a speed of ``bench.speeds``: the target maximum screen displacement between the two
I-frames in px at ``bench.speed_reference_width`` px, scaled with the frame width; the motion's
amplitude is calibrated to it from the flows and the measured displacement is reported.
"""
from __future__ import annotations

from typing import NamedTuple

from bench.reproject.evaluation import INIT_FLAGS, bench_methods, evaluate_case, init_variants, search_params
from bench.reproject.ground_truth import CaseFrames, case_frames
from bench.reproject.motions import SCENARIOS, calibrate, rest_pivot, scenario_motion

META_KEYS = ("scenario", "speed", "target_px", "amplitude", "width", "height", "supersample")


class KeptCase(NamedTuple):
    """The frames and row metadata of the case the ablation reuses."""
    frames: CaseFrames
    meta: dict


def _case_record(kind: str, speed: str, tgt: float, s: float, fr: CaseFrames, width: int, height: int) -> dict:
    """A ``cases`` entry: the motion, its measured flow statistics and the median render ms."""
    return {"scenario": kind, "speed": speed, "target_px": tgt, "amplitude": s, "width": width, "height": height,
            "supersample": int(fr.supersample), **{f"flow_{k}": v for k, v in fr.flow.items()},
            "render_ms_median": float(sorted(fr.render_ms)[len(fr.render_ms) // 2])}


def run_scenarios(cfg, scene, model, log=print, supersample: int = 1, speeds=None, ns=None, amplitudes=None,
                  keep_case=None) -> tuple[list[dict], list[dict], KeptCase | None]:
    """(per-B-frame rows, case records, the case ``keep_case`` = (scenario, speed)) for every
    scenario x speed x n. ``amplitudes`` {(scenario, speed): s} reuses calibrated motions."""
    b = cfg.bench
    W, H = int(cfg.camera.width), int(cfg.camera.height)
    px_scale = W / float(b.speed_reference_width)
    params = search_params(cfg.reproject)[0]
    methods = bench_methods(b)
    eval_ns = [int(n) for n in (ns if ns is not None else b.ns)]
    render_ns = sorted(set(eval_ns) | ({int(n) for n in b.ablation_ns} if keep_case else set()))
    rows, cases, keep = [], [], None
    for kind in b.scenarios:
        if kind not in SCENARIOS:
            raise ValueError(f"bench.scenarios: unknown {kind!r}; choose from {', '.join(SCENARIOS)}")
        for speed in (speeds if speeds is not None else b.run_speeds):
            if speed not in b.speeds:
                raise ValueError(f"bench.run_speeds: {speed!r} is not a key of bench.speeds ({', '.join(b.speeds)})")
            tgt = float(b.speeds[speed]) * px_scale
            if amplitudes and (kind, speed) in amplitudes:
                s = amplitudes[kind, speed]
            else:
                s, _ = calibrate(scene, kind, tgt, W, H, int(b.calibrate_steps), float(b.calibrate_tolerance),
                                 camera_offset=list(b.camera_offset))
            motion = scenario_motion(scene, kind, s, W, H, camera_offset=list(b.camera_offset))
            fr = case_frames(scene, model, motion, render_ns, rest_pivot(scene, motion.object_id), supersample)
            case = _case_record(kind, speed, tgt, s, fr, W, H)
            cases.append(case)
            log(f"[{kind}/{speed}{' AA x%d' % supersample if supersample > 1 else ''}] amplitude {s:.4f}: max displacement "
                f"{fr.flow['max_px']:.2f} px (target {tgt:.2f}, p99 {fr.flow['p99_px']:.2f})")
            meta = {k: case[k] for k in META_KEYS}
            meta["max_px"] = fr.flow["max_px"]
            for n in eval_ns:
                rows += evaluate_case(fr, n, params, methods, int(b.repeats), bool(b.flip), meta)
            if keep_case is not None and (kind, speed) == tuple(keep_case):
                keep = KeptCase(fr, meta)
    return rows, cases, keep


def run_ablation(cfg, keep: KeptCase | None) -> list[dict]:
    """The bidirectional method with every on/off combination of its seeds (plain, dual, latest)."""
    b = cfg.bench
    if not keep:
        return []
    rows = []
    for n in (int(n) for n in b.ablation_ns):
        for name, flags in init_variants().items():
            rs = evaluate_case(keep.frames, n, search_params(cfg.reproject, **flags)[0], ["bidirectional"],
                               int(b.repeats), False, keep.meta)
            rows += [{**r, "variant": name, **{f"init_{f}": bool(flags[f]) for f in INIT_FLAGS}} for r in rs]
    return rows
