"""The main job's body (``python -m experiments.animate``): the animated sequence of a trained RRF with
reprojected B-frames, its checks against path-traced references, timings, and the report files.

``run_main_job`` takes the loaded scene and model and the command's resolved config (a plain dict:
its ``animate``, ``camera``, ``render``, ``reproject`` and ``seed`` sections); the entry point obtains
the model and passes the run record's extras (backend, versions, config).
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, NamedTuple

import numpy as np


def check_settings(animate: Mapping) -> None:
    """ValueError (one line) for animate settings the job cannot run; call before training a model."""
    if int(animate["n"]) < 1:
        raise ValueError(f"animate.n must be >= 1, got {animate['n']}")
    if int(animate["reference_spp"]) < 1:
        raise ValueError(f"animate.reference_spp must be >= 1, got {animate['reference_spp']}")
    fast = animate.get("fast_silhouettes", "mix")
    if fast not in ("nearer", "mix"):
        raise ValueError(f"animate.fast_silhouettes must be nearer or mix (the fast mode re-renders nothing), got {fast!r}")
    if int(animate.get("rerender_rounds", 0)) < 0:
        raise ValueError(f"animate.rerender_rounds must be >= 0 (0: off), got {animate['rerender_rounds']}")
    span = float(animate.get("object_span", 0.8))
    if not 0.0 < span <= 1.0:
        raise ValueError(f"animate.object_span must be in (0, 1] (a share of each declared movable range), got {span}")


def main_motion(scene, config: Mapping):
    """The main job's motion (rrf.scene.motion.default_motion) from the command's resolved config."""
    from rrf.scene.motion import default_motion

    a, cam = config["animate"], config["camera"]
    return default_motion(scene, int(cam["width"]), int(cam["height"]), float(a["camera_sweep"]),
                          float(a["light_sweep"]), float(a["object_sweep"]), float(a.get("object_span", 0.8)))


def check_motion_range(scene, config: Mapping):
    """ValueError (one line) when the motion of any object leaves its declared movable range
    (rrf.scene.poses) or a movable point light leaves its own box (rrf.scene.point_lights.light_set);
    returns the motion."""
    from rrf.scene.point_lights import frame_lights
    from rrf.scene.poses import check_motion

    motion = main_motion(scene, config)
    for end in motion.light:
        frame_lights(scene, end)
    check_motion(scene, motion.object_id, motion.object_translation, motion.object_angle_deg)
    for oid, trs, angs, _pivot in (*motion.others, *motion.spots):
        check_motion(scene, oid, trs, angs)
    return motion


def moving_parts(motion, scene=None) -> dict:
    """What the motion moves (metrics.json ``moving``, which the report's sentences read): ``camera``,
    ``light`` (bool), ``object`` (the first object whose pose changes, or None) and ``objects`` (all of
    them, rrf.scene.motion.moving_objects); with several point lights (``scene``'s) also ``lights``,
    the ids of those that move, and ``fixed_lights``, those that stay; ``spots``, the declared spot
    lights that move (absent when none does)."""
    from rrf.scene.motion import moving_objects

    moves = lambda pair: not np.array_equal(np.asarray(pair[0], np.float64), np.asarray(pair[1], np.float64))  # noqa: E731
    objs = moving_objects(motion)
    out = {"camera": bool(moves(motion.cam_origin) or moves(motion.cam_target)), "light": bool(moves(motion.light)),
           "object": objs[0] if objs else None, "objects": objs}
    specs = getattr(scene, "point_lights", ()) if scene is not None else ()
    if specs:
        a, b = (np.asarray(e, np.float64).reshape(-1, 3) for e in motion.light)
        names = [s.name for s in specs if s.movable]
        out["lights"] = [n for n, p, q in zip(names, a, b) if not np.array_equal(p, q)]
        out["fixed_lights"] = [s.name for s in specs if s.name not in out["lights"]]
    spots = [oid for oid, trs, angs, _ in getattr(motion, "spots", ()) if moves(trs) or moves(angs)]
    if spots:  # declared spot lights whose pose changes (rrf.scene.spot_lights)
        out["spots"] = spots
    return out


def sequence_rates(recs: list, n: int) -> dict:
    """Frame rates and per-stage times from the frames the sequence rendered (its warm-up render
    excluded): ``effective_fps`` = frames shown / (sum of I-frame and B-frame ms, the B-frames'
    share of their interval's motion flows and re-render of failed pixels included); ``rrf_every_frame_fps`` = 1000 / median ms of the RRF
    renders of frames in motion (the I-frames and the checked frames' every-frame RRF renders);
    ``stage_ms_motion`` = per-stage median/min/max over those same renders. (The contract's
    ``stage_ms``, re-renders of one warmed view, is added by :func:`main_summary`.)"""
    from frames.timing import summarize

    renders = [r["stages_ms"] for r in recs if r["kind"] == "I"] + [r["rrf_stages_ms"] for r in recs if "rrf_stages_ms" in r]
    stages = {k: summarize([t[k] for t in renders]) for k in renders[0]}
    i_ms = [r["ms"] for r in recs if r["kind"] == "I"]
    b = [r for r in recs if r["kind"] == "B"]
    b_ms = [r["ms"] for r in b] if b else [0.0]
    total_s = (sum(i_ms) + sum(r["ms"] for r in b)) / 1000.0
    return {
        "stage_ms_motion": stages, "iframe_ms": summarize(i_ms), "bframe_ms": summarize(b_ms),
        "bframe_reproject_ms": summarize([r.get("reproject_ms", r["ms"]) for r in b] or [0.0]),
        "bframe_fallback_ms": summarize([r.get("fallback_ms", 0.0) for r in b] or [0.0]),
        "bframe_flow_ms": summarize([r.get("flow_ms", 0.0) for r in b] or [0.0]),
        "rrf_renders_in_motion": len(renders), "sequence_compute_s": total_s,
        "effective_fps": len(recs) / max(total_s, 1e-9),
        "rrf_every_frame_fps": 1000.0 / stages["total"]["median"],
        "timing_note": ("rates and stage_ms_motion from the frames this sequence rendered (warm-up render excluded): "
                        "I-frames and checked frames' RRF renders for stage_ms_motion and rrf_every_frame_fps; every "
                        "I-frame and B-frame (with its share of the interval's motion flows and its re-render of failed pixels) "
                        "for effective_fps; stage_ms "
                        "(docs/design.md) re-renders one warmed view"),
    }


def b_mean(recs: list, key: str) -> float:
    """Mean of a B-frame record field over the sequence's B-frames (0 without B-frames)."""
    vals = [r.get(key, 0.0) for r in recs if r["kind"] == "B"]
    return float(np.mean(vals)) if vals else 0.0


def fast_mode_summary(recs: list, rates: Mapping, silhouettes: str = "nearer") -> dict:
    """The B-frames made a second time with the rejection rules off (``alt_*`` records of
    ``render_sequence``): effective fps with those B-frames and the same I-frames, their median ms and
    fallback ms, and their mean relMSE on the checked B-frames beside the RRF renders of the same
    frames (``rrf_relmse``); the shown mode's figures beside them for the report's table."""
    from frames.timing import summarize

    b = [r for r in recs if r["kind"] == "B"]
    i_s = sum(r["ms"] for r in recs if r["kind"] == "I") / 1000.0
    total_s = i_s + sum(r["alt_ms"] for r in b) / 1000.0
    checked = [r for r in b if "alt_relmse" in r]
    out = {"rules": f"silhouettes={silhouettes}, color_tol=0 (only unconverged pixels re-rendered)",
           "silhouettes": silhouettes, "mean_silhouette_mixed_fraction": b_mean(recs, "alt_silhouette_mixed_fraction"),
           "effective_fps": len(recs) / max(total_s, 1e-9), "bframe_ms": summarize([r["alt_ms"] for r in b]),
           "bframe_fallback_ms": summarize([r["alt_fallback_ms"] for r in b]),
           "mean_rerendered_fraction": b_mean(recs, "alt_rerendered_fraction"),
           "shown_effective_fps": rates["effective_fps"], "rrf_every_frame_fps": rates["rrf_every_frame_fps"]}
    if checked:
        out.update(b_relmse=float(np.mean([r["alt_relmse"] for r in checked])),
                   shown_b_relmse=float(np.mean([r["relmse"] for r in checked])),
                   b_rrf_relmse=float(np.mean([r["rrf_relmse"] for r in checked])))
    return out


def fast_mode_params(search: Mapping, animate: Mapping, n: int):
    """The fast mode's settings (reproject.params.SearchParams: ``animate.fast_silhouettes``, colour test
    off) when the main job compares it (``animate.compare_fast``) and the shown B-frames' rejection
    rules are on; None otherwise."""
    from reproject.params import SearchParams

    rules_on = search.get("silhouettes", "nearer") == "reject" or float(search.get("color_tol", 0.0)) > 0
    if bool(animate.get("compare_fast", True)) and rules_on and n > 1:
        return SearchParams(**{**search, "silhouettes": str(animate.get("fast_silhouettes", "mix")), "color_tol": 0.0})
    return None


class Peers(NamedTuple):
    """What the main job measures beside the sequence: re-renders of one warmed view (the contract's
    ``stage_ms``), Mitsuba's path tracer at the sequence's mean error on the middle checked frame
    (:func:`sequence.run.equal_error_path_tracing`) and the references' own noise (relMSE)."""

    warmed: dict
    equal_error: dict
    reference_noise: float


def measure_peers(scene, model, motion, seq: Mapping, config: Mapping) -> Peers:
    """:class:`Peers` after :func:`sequence.run.render_sequence` (``seq``); leaves the scene at the motion's start."""
    from rrf.realtime.renderer import render_timed
    from rrf.scene.motion import apply_state, object_pivot, state_at
    from rrf.scene.path_tracing import reference_noise
    from rrf.scene.point_lights import frame_lights, lit_for_mitsuba
    from sequence.run import equal_error_path_tracing

    seed, recs = int(config["seed"]), seq["frames"]
    pivot = object_pivot(scene, motion.object_id)
    s0 = state_at(motion, 0.0, pivot)
    apply_state(scene, s0)
    _, warmed = render_timed(scene, model, s0.camera, *frame_lights(scene, s0.light), repeats=int(config["render"]["repeats"]))
    target = float(np.mean([r["relmse"] for r in recs if "relmse" in r]))
    mid = seq["reference_frames"][len(seq["reference_frames"]) // 2]
    st = state_at(motion, float(recs[mid]["u"]), pivot)
    apply_state(scene, st)
    with lit_for_mitsuba(scene, st.light):
        ee = equal_error_path_tracing(scene, st.camera, target, seq["references"][mid].full, seed=seed + 99)
        noise = reference_noise(scene, st.camera, int(config["animate"]["reference_spp"]), seed=seed + 31337)
    apply_state(scene, s0)
    return Peers(warmed, ee, noise)


def error_by_kind(recs: list) -> dict:
    """Mean relMSE, PSNR and FLIP of the checked I- and B-frames, and of the RRF renders of the same
    frames (for the B-frames: what reprojection costs in error)."""
    checked = [r for r in recs if "relmse" in r]
    by_kind = {}
    for kind in ("I", "B"):
        rs = [r for r in checked if r["kind"] == kind]
        if rs:
            by_kind[kind] = {m: float(np.mean([r[m] for r in rs])) for m in ("relmse", "psnr", "flip")}
            by_kind[kind].update(rrf_relmse=float(np.mean([r["rrf_relmse"] for r in rs])),
                                 rrf_psnr=float(np.mean([r["rrf_psnr"] for r in rs])))
    return by_kind


def main_summary(scene, seq: Mapping, config: Mapping, train_metrics: Mapping, model_dir: str, peers: Peers,
                 search: Mapping, record: Mapping, motion=None) -> dict:
    """metrics.json's body (docs/design.md, Contracts): the run's settings, what its ``motion`` moves
    (:func:`moving_parts`), the model's training figures, the sequence's rates (:func:`sequence_rates`)
    and errors, the peers, every frame's record and ``record``."""
    import jax

    from rrf.scene.poses import describe as describe_movable

    a, cam, tm, recs, n = config["animate"], config["camera"], train_metrics, seq["frames"], int(config["animate"]["n"])
    ee = peers.equal_error
    return {
        "scene": scene.name, "num_frames": seq["num_frames"], "n": n, "width": int(cam["width"]),
        "height": int(cam["height"]), "jax_backend": jax.default_backend(), "seed": int(config["seed"]), "model_dir": model_dir,
        "attributes": tm["attributes"], "movable": describe_movable(scene),
        **({"moving": moving_parts(motion, scene)} if motion is not None else {}), "num_partitions": tm["num_partitions"],
        "leaves_stopped_by": tm.get("leaves_stopped_by", {}), "num_params": tm["num_params"],
        "model_bytes": tm["model_bytes"], "datagen_s": tm["datagen_s"], "train_s": tm["train_s"],
        "val_relmse_indirect": tm["val_relmse_indirect"], "reference_spp": int(a["reference_spp"]),
        **sequence_rates(recs, n), "stage_ms": peers.warmed,
        "path_tracing_equal_error_fps": 1.0 / max(ee["seconds_at_target"], 1e-9),
        "equal_error": ee, "error_by_kind": error_by_kind(recs), "reference_noise_relmse": peers.reference_noise,
        **{f"mean_{k}": b_mean(recs, k) for k in ("fail_fraction", "rerendered_fraction", "color_rejected_fraction",
                                                   "silhouette_fraction")},
        "color_tol": float(search.get("color_tol", 0.0)), "silhouettes": str(search.get("silhouettes", "nearer")),
        "frames": recs, **dict(record),
    }


def write_outputs(out: Path, summary: dict, model_bytes: int, fps: int) -> Path:
    """The video, contact sheet, plots, ``metrics.json`` (with its ``timing_table``) and ``report.md``;
    prints the table and the three rates; returns the report's path."""
    from frames.atomic import write_json_atomic
    from sequence.report import contact_sheet, error_maps, metric_plots, timing_table, write_report, write_video

    recs = summary["frames"]
    files = {
        "video": write_video(out, summary["num_frames"], fps),
        "contact": contact_sheet(out, recs),
        "plots": metric_plots(out, recs),
        "errors": error_maps(out, recs),
    }
    table = timing_table(summary["scene"], model_bytes, summary["stage_ms_motion"], summary["bframe_ms"], summary["stage_ms"])
    summary["timing_table"] = table
    write_json_atomic(out / "metrics.json", summary)
    report = write_report(out, summary, table, files)
    print(table)
    print(f"effective {summary['effective_fps']:.1f} fps vs RRF every frame {summary['rrf_every_frame_fps']:.1f} fps "
          f"vs path tracing at equal error {summary['path_tracing_equal_error_fps']:.3f} fps; report: {report}")
    return report


def run_main_job(scene, model, train_metrics: Mapping, model_dir: str, config: Mapping, record: Mapping) -> dict:
    """Render the sequence into ``config["animate"]["out_dir"]``; write its frames, video, plots,
    ``metrics.json`` (the summary, with ``record`` merged in) and ``report.md``; return the summary."""
    from reproject.params import SearchParams
    from reproject.run import params_from_config
    from rrf.realtime.renderer import set_direct_spp
    from rrf.scene.extent import length_unit
    from rrf.scene.motion import pixel_motion
    from sequence.run import BFrameSettings, ReferenceChecks, render_sequence

    a, seed = config["animate"], int(config["seed"])
    check_settings(a)
    set_direct_spp(scene, config.get("render") or {})
    n = int(a["n"])
    out = Path(a["out_dir"])
    out.mkdir(parents=True, exist_ok=True)
    motion = check_motion_range(scene, config)
    search, _fallback = params_from_config(config["reproject"])
    alt = fast_mode_params(search, a, n)
    bframes = BFrameSettings(SearchParams(**search), alt=alt, one_launch=bool(a.get("one_launch", True)))
    seq = render_sequence(scene, model, motion, int(a["frames"]), n, out, bframes,
                          ReferenceChecks(int(a["reference_every"]), int(a["reference_spp"]), seed))
    peers = measure_peers(scene, model, motion, seq, config)
    summary = main_summary(scene, seq, config, train_metrics, model_dir, peers, search, record, motion)
    if int(a.get("rerender_rounds", 0)) > 0:
        from rrf.scene.motion import object_pivot
        from sequence.rerender_paths import measure
        from sequence.run import plan_sequence

        plan = plan_sequence(int(a["frames"]), n, int(a["reference_every"]))
        summary["rerender_paths"] = measure(out / "frames", scene, model, motion, object_pivot(scene, motion.object_id),
                                            plan, int(a["rerender_rounds"]))
    summary["pixel_motion"] = pixel_motion(scene, motion)
    summary["length_unit"] = length_unit(scene)
    summary["direct_samples"] = {"direct_spp": scene.direct_spp, "penumbra_spp": scene.penumbra_spp,
                                 "environment_spp": scene.environment_spp}
    if alt is not None:
        summary["fast_mode"] = fast_mode_summary(summary["frames"], summary, alt.silhouettes)
    write_outputs(out, summary, train_metrics["model_bytes"], int(a["fps"]))
    return summary
