"""The timing part of the reprojection benchmark at ``bench.timing_size``: one B-frame against an RRF
I-frame (``render_timed``) and a path-traced reference (``render_reference``) of the same size,
measured in the same run, and the B-frame against its memory floor."""
from __future__ import annotations

import numpy as np

from bench.reproject.evaluation import evaluate_case, search_params
from bench.reproject.ground_truth import case_frames
from bench.reproject.motions import calibrate, rest_pivot, scenario_motion


def memory_limit(prev, nxt, n: int, params, repeats: int) -> dict:
    """The B-frame against its memory floor, this run: bytes it must touch (reproject.profile.bframe_bytes),
    copy bandwidth (jitted x + 0, numpy copyto; 64 MiB), per-B-frame wall / CPU ms of the dense one-frame
    kernel and of the interval kernel in interleaved rounds, their ratios to the floor (bytes /
    bandwidth), and the interval kernel's stages at alpha = 1/2 (reproject.profile.stage_times)."""
    from frames.timing import summarize
    from reproject.interpolate import check_pair
    from reproject.profile import bframe_bytes, copy_bandwidth, kernel_rounds, stage_times

    arrs = check_pair(prev, nxt)
    h, w = arrs[1].shape
    nbytes = bframe_bytes(h, w)
    bw = copy_bandwidth(repeats=max(3, repeats))
    kr = kernel_rounds(arrs, n, params, max(3, repeats))
    stages = stage_times(arrs, 0.5, params, max(3, repeats))
    floor = {k: 1e3 * nbytes / (v["gb_s"] * 1e9) for k, v in bw.items()}
    summ = lambda v: {"wall": summarize(v["wall"]), "cpu": summarize(v["cpu"])}
    out = {"bytes": nbytes, "bandwidth_gb_s": {k: v["gb_s"] for k, v in bw.items()},
           "copy_ms": {k: summ(v) for k, v in bw.items()}, "floor_ms": floor,
           "dense": summ(kr["dense"]), "interval": summ(kr["interval"]),
           "stages_ms": {k: summ(v) for k, v in stages.items()}}
    out["ratio_to_floor"] = {k: out[k]["wall"]["median"] / floor["numpy_copyto"] for k in ("dense", "interval")}
    out["ratio_to_floor_jax_copy"] = {k: out[k]["wall"]["median"] / floor["jax_x_plus_0"] for k in ("dense", "interval")}
    return out


def _timing_amplitude(cfg, scene, cases) -> float:
    """The amplitude of the timing case: the scenario case's when it ran, else calibrated now (at camera.width)."""
    b = cfg.bench
    case = next((c for c in cases if c["scenario"] == b.timing_scenario and c["speed"] == b.timing_speed), None)
    if case is not None:
        return case["amplitude"]
    s, _ = calibrate(scene, b.timing_scenario, float(b.speeds[b.timing_speed]) * int(cfg.camera.width) / float(b.speed_reference_width),
                     int(cfg.camera.width), int(cfg.camera.height), int(b.calibrate_steps), float(b.calibrate_tolerance),
                     camera_offset=list(b.camera_offset))
    return s


def _iframe_and_reference(cfg, scene, model, motion, pivot, log, b_ms, S: int) -> tuple[dict, list]:
    """(render_timed stats of the RRF I-frame at u = 0, seconds of each path-traced reference) at S x S."""
    from rrf.scene.motion import apply_state, state_at
    from rrf.scene.reference import render_reference
    from rrf.realtime.renderer import render_timed

    b = cfg.bench
    st = state_at(motion, 0.0, pivot)
    apply_state(scene, st)
    _, stats = render_timed(scene, model, st.camera, st.light[None], repeats=int(b.timing_render_repeats))
    log(f"[timing {S}x{S}] B-frame {np.median(b_ms):.1f} ms, RRF I-frame {stats['total']['median']:.1f} ms; "
        f"path tracing {int(b.timing_reference_spp)} spp ...")
    ref_s = []
    for r in range(max(1, int(b.timing_reference_repeats))):
        ref = render_reference(scene, st.camera, int(b.timing_reference_spp), seed=int(cfg.seed) + r)
        ref_s.append(ref.seconds)
    scene.reset_poses()
    return stats, ref_s


def _log_memory_limit(log, S: int, limit: dict) -> None:
    log(f"[timing {S}x{S}] per B-frame: dense kernel {limit['dense']['wall']['median']:.1f} ms, interval kernel "
        f"{limit['interval']['wall']['median']:.1f} ms; floor {limit['floor_ms']['numpy_copyto']:.2f} ms "
        f"({limit['bytes'] / 1e6:.1f} MB at {limit['bandwidth_gb_s']['numpy_copyto']:.1f} GB/s): ratio "
        f"{limit['ratio_to_floor']['dense']:.0f}x -> {limit['ratio_to_floor']['interval']:.0f}x")


def run_timing(cfg, scene, model, cases, log=print) -> dict:
    """One B-frame vs an RRF I-frame vs a path-traced reference, all at bench.timing_size, this run."""
    b = cfg.bench
    S = int(b.timing_size)
    s = _timing_amplitude(cfg, scene, cases)
    motion = scenario_motion(scene, b.timing_scenario, s, S, S, camera_offset=list(b.camera_offset))
    pivot = rest_pivot(scene, motion.object_id)
    n = int(b.timing_n)
    fr = case_frames(scene, model, motion, [n], pivot)
    meta = {"scenario": b.timing_scenario, "speed": b.timing_speed, "amplitude": s, "width": S, "height": S,
            "supersample": 1, "max_px": fr.flow["max_px"], "target_px": float(b.speeds[b.timing_speed]) * S / float(b.speed_reference_width)}
    brow = evaluate_case(fr, n, search_params(cfg.reproject)[0], ["bidirectional"], int(b.repeats), False, meta)
    b_ms = [r["ms"] for r in brow]
    limit = memory_limit(fr.prev, fr.next, n, search_params(cfg.reproject)[0], int(b.repeats))
    _log_memory_limit(log, S, limit)
    variants = None
    if b.variants:
        from bench.reproject.variants import measure_variants, settings

        variants = measure_variants(fr, n, meta, settings(cfg.reproject, b.variants), int(b.variant_rounds))
    stats, ref_s = _iframe_and_reference(cfg, scene, model, motion, pivot, log, b_ms, S)
    bmed = float(np.median(b_ms))
    rrf_ms = stats["total"]["median"]
    ref_ms = 1e3 * float(np.median(ref_s))
    out = {
        "width": S, "height": S, "n": n, "amplitude": s, "max_px": fr.flow["max_px"],
        "bframe_ms": bmed, "bframe_ms_min": float(min(r["ms_min"] for r in brow)),
        "bframe_ms_max": float(max(r["ms_max"] for r in brow)), "bframe_rows": brow,
        "rrf_iframe_ms": rrf_ms, "rrf_iframe_stats_ms": stats, "rrf_repeats": int(b.timing_render_repeats),
        "reference_spp": int(b.timing_reference_spp), "reference_ms": ref_ms,
        "reference_ms_min": 1e3 * min(ref_s), "reference_ms_max": 1e3 * max(ref_s), "reference_runs": len(ref_s),
        "ratio_vs_rrf": bmed / rrf_ms, "ratio_vs_reference": bmed / ref_ms,
        "num_partitions": int(model.num_leaves), "num_params": int(model.num_params),
        "memory_limit": limit, "dense_bframe_ms": limit["dense"]["wall"]["median"],
        "ratio_vs_rrf_dense": limit["dense"]["wall"]["median"] / rrf_ms,
    }
    if variants is not None:
        out["variants"] = variants
        for r in variants["settings"].values():
            r["ratio_vs_rrf"] = r["wall_ms"]["median"] / rrf_ms
    log(f"[timing {S}x{S}] reference {ref_ms / 1e3:.1f} s; B/I-frame {100 * out['ratio_vs_rrf']:.2f}%, "
        f"B/reference {100 * out['ratio_vs_reference']:.4f}%")
    return out
