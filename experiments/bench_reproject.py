"""Benchmark of B-frame reprojection against frames rendered at t + alpha:
``python -m experiments.bench_reproject [bench.ns=[2,4] bench.speeds={slow:3} camera.width=.. ...]``.

Ground truth: the deterministic RRF renderer (direct light by shadow rays + RRF indirect; no Monte
Carlo noise, so PSNR measures reprojection error only) renders the I-frames at t and t + 1 and every
frame at t + alpha (alpha = k / n) with the camera, the movable object and the light at their
interpolated poses (``rrf.animation.state_at``, u = alpha over one I-frame interval). I-frame flows
come from ``rrf.animation.flows_between``. The model is ``experiments.animate.obtain_model``'s (cached
per config); its accuracy does not matter here because I-frames and ground truth share the renderer.

Scenarios (light fixed, diffuse ``cornell_box``): ``camera`` (the camera translates sideways, up and
forward while turning), ``object`` (the scene's movable object slides and turns about its centre) and
``both``. Each runs at the speeds of ``bench.speeds``: the target maximum screen displacement between
the two I-frames in pixels at ``bench.speed_reference_width`` (256) px, scaled with the frame width;
the motion's amplitude is calibrated to it from the flows and the measured displacement is reported.

Methods: ``reproject.evaluate`` (the bidirectional method and every baseline in one harness: reverse
reprojection, forward splatting, cross-fade, ffmpeg minterpolate, which is skipped when unavailable).
Rows per B-frame: PSNR, FLIP, relMSE, fail fraction, ms (median of ``bench.repeats`` runs after a
warm-up, min, max). Also: an initialisation ablation (every on/off combination of plain / dual / latest
seeds), the glossy-highlight limitation (``cornell_glossy`` under a moving light, camera fixed, against
the diffuse scene under the same light motion, with a ground truth / ours / error PNG triplet), and a
timing comparison at ``bench.timing_size``: one B-frame against an RRF I-frame (``render_timed``) and a
path-traced reference (``render_reference``) of the same size, measured in the same run.

Outputs in the run directory (``bench.out_dir``, Hydra's run dir): results.json (rows, summary,
targets, resolved config, package versions, backend), results.csv, summary.md (also printed), plots/
and glossy/. Every file is written atomically.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import hydra
from hydra.core.config_store import ConfigStore

from experiments.common import check_overrides, one_line_errors
from experiments.config import Config

SCENARIOS = ("camera", "object", "both")
METHODS = ("bidirectional", "reverse", "splat", "crossfade", "minterpolate")
INIT_FLAGS = ("plain", "dual", "latest")

# Motion directions per unit of amplitude s (world units); the motion runs from -s/2 to +s/2 about the
# scene's default camera and the object's rest pose, so every frame stays near the trained views.
CAM_ORIGIN_DIR = (1.0, 0.25, -0.5)  # sideways, up, forward
CAM_TARGET_DIR = (0.5, 0.1, 0.0)  # the target moves less: the camera also turns
OBJ_TRANSLATION_DIR = (-1.0, 0.0, 0.6)
OBJ_DEG_PER_UNIT = 60.0  # turn of the object about its centre per unit of amplitude
LIGHT_DIR = (1.0, 0.0, 0.5)  # light motion of the glossy case, per unit of sweep


@dataclass
class BenchSection:
    out_dir: str = "runs/bench_reproject/${now:%Y-%m-%d_%H-%M-%S}"
    scenarios: List[str] = field(default_factory=lambda: list(SCENARIOS))
    # Target max screen displacement between I-frames, px at speed_reference_width (scaled with camera.width).
    speeds: Dict[str, float] = field(default_factory=lambda: {"slow": 3.0, "moderate": 10.0, "fast": 30.0})
    speed_reference_width: int = 256
    run_speeds: List[str] = field(default_factory=lambda: ["slow", "moderate", "fast"])  # keys of speeds to run
    ns: List[int] = field(default_factory=lambda: [2, 4, 8])
    methods: List[str] = field(default_factory=lambda: list(METHODS))
    ffmpeg: bool = True  # minterpolate (skipped anyway when no ffmpeg binary is found)
    flip: bool = True
    repeats: int = 5  # timed runs per measurement after one warm-up
    calibrate_steps: int = 5  # secant steps scaling a motion to its target displacement
    calibrate_tolerance: float = 0.02  # relative
    ablation: bool = True
    ablation_scenario: str = "both"
    ablation_speed: str = "moderate"
    ablation_ns: List[int] = field(default_factory=lambda: [4, 8])
    glossy: bool = True
    glossy_scene: str = "cornell_glossy"
    glossy_compare_scene: str = "cornell_box"
    glossy_light_sweep: float = 0.4  # world units the light moves between the I-frames
    glossy_n: int = 4
    glossy_run_dir: Optional[str] = None  # trained model of glossy_scene; None: obtain_model's cache
    timing: bool = True
    timing_size: int = 512
    timing_scenario: str = "both"
    timing_speed: str = "moderate"  # the world motion calibrated at camera.width, rendered at timing_size
    timing_n: int = 4
    timing_render_repeats: int = 5
    timing_reference_spp: int = 256
    timing_reference_repeats: int = 1
    plots: bool = True
    progress: bool = True


@dataclass
class BenchConfig(Config):
    bench: BenchSection = field(default_factory=BenchSection)


ConfigStore.instance().store(name="bench_schema", node=BenchConfig)


# --------------------------------------------------------------------------------------------------
# Scenes, motions, rendering
# --------------------------------------------------------------------------------------------------

def scenario_motion(scene, kind: str, s: float, width: int, height: int, light_sweep: float = 0.0):
    """rrf.animation.Motion of scenario ``kind`` (camera | object | both | light) at amplitude ``s``."""
    import numpy as np

    from rrf.animation import Motion

    if kind not in SCENARIOS + ("light", "static"):
        raise ValueError(f"unknown scenario {kind!r}; choose from {', '.join(SCENARIOS)}")
    d = scene.defaults
    o, t, l = (np.asarray(v, np.float64) for v in (d.camera_origin, d.camera_target, d.light))
    pair = lambda x, dx: (tuple(x - 0.5 * dx), tuple(x + 0.5 * dx))
    cam = kind in ("camera", "both")
    obj = kind in ("object", "both")
    if obj and not d.movable:
        raise ValueError(f"scene {scene.name} has no movable object (scene defaults .movable)")
    zero = np.zeros(3)
    return Motion(
        cam_origin=pair(o, s * np.asarray(CAM_ORIGIN_DIR) if cam else zero),
        cam_target=pair(t, s * np.asarray(CAM_TARGET_DIR) if cam else zero),
        light=pair(l, light_sweep * np.asarray(LIGHT_DIR)),
        object_id=d.movable[0] if obj else None,
        object_translation=pair(zero, s * np.asarray(OBJ_TRANSLATION_DIR)) if obj else ((0.0,) * 3, (0.0,) * 3),
        object_angle_deg=(-0.5 * OBJ_DEG_PER_UNIT * s, 0.5 * OBJ_DEG_PER_UNIT * s) if obj else (0.0, 0.0),
        up=tuple(d.camera_up), fov=float(d.camera_fov), width=int(width), height=int(height),
    )


def rest_pivot(scene, object_id):
    """Rotation centre of ``object_id``: its bounding-box centre at the rest pose."""
    from rrf.animation import object_pivot

    if object_id is None:
        return None
    scene.reset_poses()
    return object_pivot(scene, object_id)


def flow_stats(fwd, z0, bwd, z1) -> dict:
    """Screen displacement between two I-frames from their flows, px: max and 99th percentile over
    surface pixels (finite depth) of both directions, and the max over background pixels."""
    import numpy as np

    mags, bg = [], [0.0]
    for f, z in ((fwd, z0), (bwd, z1)):
        m = np.hypot(f[..., 0], f[..., 1])
        hit = np.isfinite(z)
        mags.append(m[hit])
        if (~hit).any():
            bg.append(float(m[~hit].max()))
    allm = np.concatenate(mags) if mags else np.zeros(1)
    if allm.size == 0:
        allm = np.zeros(1)
    return {"max_px": float(allm.max()), "p99_px": float(np.percentile(allm, 99)), "bg_max_px": float(max(bg))}


def measure_displacement(scene, motion, pivot) -> dict:
    """flow_stats of a motion's two end states from their G-buffers (no lighting: cheap)."""
    from rrf.animation import apply_state, flows_between, state_at
    from rrf.gbuffer import trace_gbuffer

    s0, s1 = state_at(motion, 0.0, pivot), state_at(motion, 1.0, pivot)
    p0 = apply_state(scene, s0)
    g0 = trace_gbuffer(scene, s0.camera).gbuffer
    p1 = apply_state(scene, s1)
    g1 = trace_gbuffer(scene, s1.camera).gbuffer
    fwd, bwd = flows_between(g0, s0, p0, g1, s1, p1)
    return flow_stats(fwd, g0.depth, bwd, g1.depth)


def calibrate(scene, kind: str, target_px: float, width: int, height: int, steps: int = 5, tol: float = 0.02,
              s0: float = 0.1) -> tuple[float, dict]:
    """Amplitude s whose max screen displacement is ``target_px`` (secant steps on s); (s, stats)."""
    import numpy as np

    pivot = rest_pivot(scene, scene.defaults.movable[0] if kind in ("object", "both") else None)
    meas = lambda s: measure_displacement(scene, scenario_motion(scene, kind, s, width, height), pivot)
    s, st = s0, meas(s0)
    hist = [(0.0, 0.0), (s, st["max_px"])]
    for _ in range(max(0, steps)):
        if abs(st["max_px"] / target_px - 1.0) <= tol:
            break
        (sa, da), (sb, db) = hist[-2], hist[-1]
        s_new = sb + (target_px - db) * (sb - sa) / (db - da) if abs(db - da) > 1e-9 else sb * target_px / max(db, 1e-9)
        s_new = float(np.clip(s_new, 0.2 * sb, 5.0 * sb))
        s, st = s_new, meas(s_new)
        hist.append((s, st["max_px"]))
    scene.reset_poses()
    return float(s), st


def render_states(scene, model, motion, us, pivot):
    """[(state, poses, RenderedFrame)] at normalised times ``us`` (the RRF renderer, deterministic)."""
    from rrf.animation import apply_state, state_at
    from rrf.renderer import render_frame

    out = []
    for u in us:
        st = state_at(motion, float(u), pivot)
        poses = apply_state(scene, st)
        out.append((st, poses, render_frame(scene, model, st.camera, st.light[None])))
    scene.reset_poses()
    return out


def case_frames(scene, model, motion, ns, pivot) -> dict:
    """I-frames (with flows) at u = 0, 1 and ground truth at every alpha = k / n for n in ``ns``.

    Renders u = j / L, j = 0..L, L = lcm(ns), once: every k / n is one of them."""
    import math

    from frames.exr import FrameBuffers
    from rrf.animation import flows_between

    L = 1
    for n in ns:
        L = L * int(n) // math.gcd(L, int(n))
    rendered = render_states(scene, model, motion, [j / L for j in range(L + 1)], pivot)
    (s0, p0, f0), (s1, p1, f1) = rendered[0], rendered[-1]
    fwd, bwd = flows_between(f0.gbuffer, s0, p0, f1.gbuffer, s1, p1)
    prev = FrameBuffers(f0.rgb, f0.gbuffer.depth, fwd, None)
    nxt = FrameBuffers(f1.rgb, f1.gbuffer.depth, None, bwd)
    gts = {int(n): [rendered[k * (L // int(n))][2].rgb for k in range(1, int(n))] for n in ns}
    return {"prev": prev, "next": nxt, "gts": gts, "flow": flow_stats(fwd, f0.gbuffer.depth, bwd, f1.gbuffer.depth),
            "render_ms": [r[2].times_ms["total"] for r in rendered]}


# --------------------------------------------------------------------------------------------------
# Evaluation
# --------------------------------------------------------------------------------------------------

def search_params(cfg, **override):
    from experiments.common import resolved_config
    from reproject.params import SearchParams
    from reproject.run import params_from_config

    kwargs, _ = params_from_config(resolved_config(cfg.reproject))
    kwargs.update(override)
    return SearchParams(**kwargs)


def init_variants() -> dict:
    """Every on/off combination of the three seeds (at least one on): name -> SearchParams kwargs."""
    import itertools

    out = {}
    for bits in itertools.product((True, False), repeat=3):
        if not any(bits):
            continue
        name = "+".join(f for f, b in zip(INIT_FLAGS, bits) if b)
        out[name] = dict(zip(INIT_FLAGS, bits))
    return out


def _methods(b) -> list[str]:
    ms = [m for m in b.methods]
    bad = sorted(set(ms) - set(METHODS))
    if bad:
        raise ValueError(f"bench.methods: unknown {bad}; choose from {', '.join(METHODS)}")
    if not b.ffmpeg:
        ms = [m for m in ms if m != "minterpolate"]
    elif "minterpolate" in ms:
        from reproject.baselines import FFmpegUnavailable, ffmpeg_exe

        try:
            ffmpeg_exe()
        except FFmpegUnavailable as exc:
            print(f"minterpolate skipped: {exc}", file=sys.stderr)
            ms = [m for m in ms if m != "minterpolate"]
    return ms


def evaluate_case(frames: dict, n: int, params, methods, repeats: int, with_flip: bool, meta: dict) -> list[dict]:
    import warnings

    from reproject.evaluate import evaluate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rows = evaluate(frames["prev"], frames["next"], frames["gts"][n], params=params, methods=methods,
                        repeats=repeats, with_flip=with_flip)
    return [{**meta, "n": int(n), **r} for r in rows]


def run_scenarios(cfg, scene, model, log=print) -> tuple[list[dict], list[dict], dict]:
    """(per-B-frame rows, case records, case frames of the ablation case) for every scenario x speed x n."""
    b = cfg.bench
    W, H = int(cfg.camera.width), int(cfg.camera.height)
    px_scale = W / float(b.speed_reference_width)
    params = search_params(cfg)
    methods = _methods(b)
    ns = sorted({int(n) for n in b.ns} | ({int(n) for n in b.ablation_ns} if b.ablation else set()))
    rows, cases, keep = [], [], {}
    for kind in b.scenarios:
        if kind not in SCENARIOS:
            raise ValueError(f"bench.scenarios: unknown {kind!r}; choose from {', '.join(SCENARIOS)}")
        for speed in b.run_speeds:
            if speed not in b.speeds:
                raise ValueError(f"bench.run_speeds: {speed!r} is not a key of bench.speeds ({', '.join(b.speeds)})")
            tgt = float(b.speeds[speed]) * px_scale
            s, cal = calibrate(scene, kind, tgt, W, H, int(b.calibrate_steps), float(b.calibrate_tolerance))
            motion = scenario_motion(scene, kind, s, W, H)
            pivot = rest_pivot(scene, motion.object_id)
            fr = case_frames(scene, model, motion, ns, pivot)
            case = {"scenario": kind, "speed": speed, "target_px": tgt, "amplitude": s, "width": W, "height": H,
                    **{f"flow_{k}": v for k, v in fr["flow"].items()}}
            cases.append(case)
            log(f"[{kind}/{speed}] amplitude {s:.4f}: max displacement {fr['flow']['max_px']:.2f} px "
                f"(target {tgt:.2f}, p99 {fr['flow']['p99_px']:.2f})")
            meta = {k: case[k] for k in ("scenario", "speed", "target_px", "amplitude", "width", "height")}
            meta["max_px"] = fr["flow"]["max_px"]
            for n in (int(n) for n in b.ns):
                rows += evaluate_case(fr, n, params, methods, int(b.repeats), bool(b.flip), meta)
            if b.ablation and kind == b.ablation_scenario and speed == b.ablation_speed:
                keep = {"frames": fr, "meta": meta}
    return rows, cases, keep


def run_ablation(cfg, keep: dict) -> list[dict]:
    from reproject.evaluate import sweep

    b = cfg.bench
    if not keep:
        return []
    fr, meta = keep["frames"], keep["meta"]
    variants = {name: search_params(cfg, **flags) for name, flags in init_variants().items()}
    rows = []
    for n in (int(n) for n in b.ablation_ns):
        for r in sweep(fr["prev"], fr["next"], fr["gts"][n], variants, repeats=int(b.repeats), with_flip=False):
            rows.append({**meta, "n": n, "variant": r["method"], **{k: v for k, v in r.items() if k != "method"},
                         "method": "bidirectional"})
    return rows


def _scene_cfg(cfg, name: str, run_dir=None):
    from omegaconf import OmegaConf, open_dict

    c = OmegaConf.merge(cfg, {"scene": {"name": name, "path": None, "light_box": None, "camera_box": None,
                                        "target_box": None}})
    with open_dict(c):
        c.run_dir = run_dir
    return c


def run_glossy(cfg, out_dir, main_scene, main_model, log=print) -> tuple[list[dict], dict]:
    """The moving-light limitation: glossy scene vs the diffuse scene under the same light motion."""
    from pathlib import Path

    import numpy as np

    from experiments.animate import obtain_model
    from experiments.common import load_scene_from_config

    b = cfg.bench
    W, H = int(cfg.camera.width), int(cfg.camera.height)
    n = int(b.glossy_n)
    params = search_params(cfg)
    methods = [m for m in _methods(b)]
    rows, images = [], {}
    for name in (b.glossy_compare_scene, b.glossy_scene):
        if name == main_scene.name:
            scene, model = main_scene, main_model
        else:
            gcfg = _scene_cfg(cfg, name, b.glossy_run_dir if name == b.glossy_scene else None)
            scene = load_scene_from_config(gcfg.scene)
            model, _, _ = obtain_model(gcfg, scene)
        motion = scenario_motion(scene, "light", 0.0, W, H, light_sweep=float(b.glossy_light_sweep))
        fr = case_frames(scene, model, motion, [n], None)
        meta = {"scenario": "light", "speed": f"sweep {float(b.glossy_light_sweep):g}", "scene": name,
                "glossy": bool(scene.glossy.any()), "target_px": 0.0, "amplitude": float(b.glossy_light_sweep),
                "width": W, "height": H, "max_px": fr["flow"]["max_px"]}
        rows += evaluate_case(fr, n, params, methods, int(b.repeats), bool(b.flip), meta)
        from reproject.interpolate import interpolate

        k = n // 2
        bf = interpolate(fr["prev"], fr["next"], n, params)[k - 1]
        images[name] = {"gt": fr["gts"][n][k - 1], "ours": bf.rgb, "alpha": k / n}
        log(f"[light/{name}] mean PSNR of bidirectional: "
            f"{np.mean([r['psnr'] for r in rows if r['scene'] == name and r['method'] == 'bidirectional']):.2f} dB")
    files = {}
    if b.plots:
        files = glossy_triplet(Path(out_dir) / "glossy", images[b.glossy_scene], f"{b.glossy_scene}, light moving "
                               f"{float(b.glossy_light_sweep):g} units, alpha = {images[b.glossy_scene]['alpha']:g}")
        files.update(glossy_triplet(Path(out_dir) / "glossy", images[b.glossy_compare_scene],
                                    f"{b.glossy_compare_scene}, same light motion", prefix=f"{b.glossy_compare_scene}_"))
    return rows, files


def run_timing(cfg, scene, model, cases, log=print) -> dict:
    """One B-frame vs an RRF I-frame vs a path-traced reference, all at bench.timing_size, this run."""
    import numpy as np

    from rrf.animation import apply_state, state_at
    from rrf.reference import render_reference
    from rrf.renderer import render_timed

    b = cfg.bench
    S = int(b.timing_size)
    case = next((c for c in cases if c["scenario"] == b.timing_scenario and c["speed"] == b.timing_speed), None)
    if case is None:
        s, _ = calibrate(scene, b.timing_scenario, float(b.speeds[b.timing_speed]) * int(cfg.camera.width) / float(b.speed_reference_width),
                         int(cfg.camera.width), int(cfg.camera.height), int(b.calibrate_steps), float(b.calibrate_tolerance))
    else:
        s = case["amplitude"]
    motion = scenario_motion(scene, b.timing_scenario, s, S, S)
    pivot = rest_pivot(scene, motion.object_id)
    n = int(b.timing_n)
    fr = case_frames(scene, model, motion, [n], pivot)
    meta = {"scenario": b.timing_scenario, "speed": b.timing_speed, "amplitude": s, "width": S, "height": S,
            "max_px": fr["flow"]["max_px"], "target_px": float(b.speeds[b.timing_speed]) * S / float(b.speed_reference_width)}
    brow = evaluate_case(fr, n, search_params(cfg), ["bidirectional"], int(b.repeats), False, meta)
    b_ms = [r["ms"] for r in brow]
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
    bmed = float(np.median(b_ms))
    rrf_ms = stats["total"]["median"]
    ref_ms = 1e3 * float(np.median(ref_s))
    out = {
        "width": S, "height": S, "n": n, "amplitude": s, "max_px": fr["flow"]["max_px"],
        "bframe_ms": bmed, "bframe_ms_min": float(min(r["ms_min"] for r in brow)),
        "bframe_ms_max": float(max(r["ms_max"] for r in brow)), "bframe_rows": brow,
        "rrf_iframe_ms": rrf_ms, "rrf_iframe_stats_ms": stats, "rrf_repeats": int(b.timing_render_repeats),
        "reference_spp": int(b.timing_reference_spp), "reference_ms": ref_ms,
        "reference_ms_min": 1e3 * min(ref_s), "reference_ms_max": 1e3 * max(ref_s), "reference_runs": len(ref_s),
        "ratio_vs_rrf": bmed / rrf_ms, "ratio_vs_reference": bmed / ref_ms,
        "num_partitions": int(model.num_leaves), "num_params": int(model.num_params),
    }
    log(f"[timing {S}x{S}] reference {ref_ms / 1e3:.1f} s; B/I-frame {100 * out['ratio_vs_rrf']:.2f}%, "
        f"B/reference {100 * out['ratio_vs_reference']:.4f}%")
    return out


# --------------------------------------------------------------------------------------------------
# Summaries, targets, files
# --------------------------------------------------------------------------------------------------

def _mean(vals):
    vals = [v for v in vals if v is not None]
    return float(sum(vals) / len(vals)) if vals else None


def case_summary(rows: list[dict]) -> list[dict]:
    """One record per (scenario, speed, n): per method the mean and min PSNR over k, mean FLIP,
    fail fraction and ms (median over k of the per-frame medians)."""
    import statistics

    keys = list(dict.fromkeys((r["scenario"], r["speed"], r["n"]) for r in rows))
    out = []
    for sc, sp, n in keys:
        rs = [r for r in rows if (r["scenario"], r["speed"], r["n"]) == (sc, sp, n)]
        rec = {"scenario": sc, "speed": sp, "n": n, "max_px": rs[0]["max_px"], "methods": {}}
        if "scene" in rs[0]:
            rec["scene"] = rs[0]["scene"]
        for m in dict.fromkeys(r["method"] for r in rs):
            mr = [r for r in rs if r["method"] == m]
            rec["methods"][m] = {
                "psnr": _mean([r["psnr"] for r in mr]), "psnr_min": min(r["psnr"] for r in mr),
                "flip": _mean([r.get("flip") for r in mr]), "fail_fraction": _mean([r["fail_fraction"] for r in mr]),
                "fail_fraction_max": max(r["fail_fraction"] for r in mr),
                "ms": float(statistics.median([r["ms"] for r in mr])), "ms_min": min(r["ms_min"] for r in mr),
                "ms_max": max(r["ms_max"] for r in mr),
            }
        out.append(rec)
    return out


def check_targets(rows: list[dict], timing: dict | None, speed: str = "moderate", n: int = 4) -> list[dict]:
    """The issue's targets (reported, not asserted) on the diffuse scenarios at ``speed``, ``n``."""
    out = []
    for sc in dict.fromkeys(r["scenario"] for r in rows):
        rs = [r for r in rows if r["scenario"] == sc and r["speed"] == speed and r["n"] == n]
        if not rs:
            continue
        by = lambda m: [r for r in rs if r["method"] == m]
        ours = by("bidirectional")
        if not ours:
            continue
        tag = f"{sc}/{speed} ({ours[0]['max_px']:.1f} px), n={n}"
        worst = min(r["psnr"] for r in ours)
        out.append({"case": tag, "target": "PSNR >= 40 dB at every alpha", "value": worst, "unit": "dB (min over alpha)",
                    "met": worst >= 40.0, "per_alpha": [round(r["psnr"], 3) for r in ours]})
        ff = max(r["fail_fraction"] for r in ours)
        out.append({"case": tag, "target": "fail fraction <= 0.5%", "value": 100 * ff, "unit": "% (max over alpha)", "met": ff <= 0.005})
        mean_ours = _mean([r["psnr"] for r in ours])
        for m, need, label in (("reverse", 3.0, "one-directional (reverse reprojection)"), ("minterpolate", 6.0, "ffmpeg minterpolate")):
            other = by(m)
            if other:
                gap = min(a["psnr"] - o["psnr"] for a, o in zip(ours, other))
                out.append({"case": tag, "target": f">= {need:g} dB above {label}", "value": gap,
                            "unit": f"dB (min over alpha; mean {mean_ours - _mean([o['psnr'] for o in other]):+.2f})",
                            "met": gap >= need})
    if timing:
        S = f"{timing['width']}x{timing['height']}"
        out.append({"case": f"timing {S}", "target": "B-frame <= 5% of an RRF I-frame", "value": 100 * timing["ratio_vs_rrf"],
                    "unit": f"% ({timing['bframe_ms']:.1f} / {timing['rrf_iframe_ms']:.1f} ms)", "met": timing["ratio_vs_rrf"] <= 0.05})
        out.append({"case": f"timing {S}", "target": f"B-frame <= 0.1% of a path-traced reference ({timing['reference_spp']} spp)",
                    "value": 100 * timing["ratio_vs_reference"],
                    "unit": f"% ({timing['bframe_ms']:.1f} ms / {timing['reference_ms'] / 1e3:.1f} s)",
                    "met": timing["ratio_vs_reference"] <= 0.001})
    return out


def _f(v, fmt="{:.2f}"):
    return "-" if v is None else fmt.format(v)


def markdown_summary(result: dict) -> str:
    rows, cases = result["rows"], result["summary"]
    methods = list(dict.fromkeys(r["method"] for r in rows))
    info = result["info"]
    lines = [f"# Reprojection benchmark: {info['scene']} {info['width']}x{info['height']}",
             "",
             f"Backend {info['backend']} (JAX {info['jax_backend']}); model {info['model_dir']} "
             f"({info['num_partitions']} partitions, {info['num_params']} parameters); ground truth: the RRF renderer "
             f"at t + alpha; PSNR dB (sRGB, clamped), mean over alpha = k/n (min in brackets for ours); "
             f"ms: median per B-frame over {info['repeats']} runs after a warm-up [min-max].",
             ""]
    head = ["scenario", "speed", "max px", "n"] + [f"PSNR {m}" for m in methods] + ["FLIP ours", "fail % ours", "ms ours"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c in cases:
        if c["scenario"] == "light":
            continue
        M = c["methods"]
        cells = [c["scenario"], c["speed"], f"{c['max_px']:.1f}", str(c["n"])]
        for m in methods:
            if m not in M:
                cells.append("-")
            elif m == "bidirectional":
                cells.append(f"**{M[m]['psnr']:.2f}** ({M[m]['psnr_min']:.2f})")
            else:
                cells.append(f"{M[m]['psnr']:.2f}")
        o = M.get("bidirectional", {})
        cells += [_f(o.get("flip"), "{:.4f}"), _f(None if not o else 100 * o["fail_fraction"], "{:.3f}"),
                  f"{o['ms']:.1f} [{o['ms_min']:.1f}-{o['ms_max']:.1f}]" if o else "-"]
        lines.append("| " + " | ".join(cells) + " |")
    ms_line = ", ".join(f"{m} {_mean([c['methods'][m]['ms'] for c in cases if m in c['methods'] and c['scenario'] != 'light']):.1f}"
                        for m in methods if any(m in c["methods"] for c in cases))
    lines += ["", f"Median ms per B-frame by method (over cases): {ms_line}.", ""]
    # Per-alpha rows of the target cases.
    tgt = [r for r in rows if r["speed"] == result["target_speed"] and r["n"] == result["target_n"]]
    if tgt:
        lines += [f"## Per alpha, {result['target_speed']} motion, n = {result['target_n']}", "",
                  "| scenario | alpha | " + " | ".join(f"PSNR {m}" for m in methods) + " | FLIP ours | fail % ours | ms ours |",
                  "|" + "---|" * (len(methods) + 5)]
        for sc in dict.fromkeys(r["scenario"] for r in tgt):
            for k in sorted({r["k"] for r in tgt if r["scenario"] == sc}):
                rk = {r["method"]: r for r in tgt if r["scenario"] == sc and r["k"] == k}
                o = rk.get("bidirectional")
                lines.append("| " + " | ".join([sc, f"{k}/{result['target_n']}"] + [_f(rk[m]["psnr"]) if m in rk else "-" for m in methods]
                             + [_f(o and o.get("flip"), "{:.4f}"), _f(o and 100 * o["fail_fraction"], "{:.3f}"),
                                _f(o and o["ms"], "{:.1f}")]) + " |")
        lines.append("")
    if result.get("ablation"):
        ab = result["ablation"]
        lines += [f"## Initialisation ablation ({ab[0]['scenario']}/{ab[0]['speed']}, {ab[0]['max_px']:.1f} px)", "",
                  "| n | seeds | PSNR mean | PSNR min | fail % mean | ms |", "|---|---|---|---|---|---|"]
        for n in dict.fromkeys(r["n"] for r in ab):
            for v in dict.fromkeys(r["variant"] for r in ab):
                rs = [r for r in ab if r["n"] == n and r["variant"] == v]
                import statistics

                lines.append(f"| {n} | {v} | {_mean([r['psnr'] for r in rs]):.2f} | {min(r['psnr'] for r in rs):.2f} | "
                             f"{100 * _mean([r['fail_fraction'] for r in rs]):.3f} | "
                             f"{statistics.median([r['ms'] for r in rs]):.1f} |")
        lines.append("")
    if result.get("glossy"):
        gl = [c for c in case_summary(result["glossy"])]
        lines += ["## Known limitation: glossy highlight under a moving light (camera fixed)", "",
                  "| scene | light move | n | " + " | ".join(f"PSNR {m}" for m in methods) + " | fail % ours |",
                  "|" + "---|" * (len(methods) + 4)]
        for c in gl:
            M = c["methods"]
            lines.append("| " + " | ".join([c.get("scene", ""), c["speed"], str(c["n"])] +
                                           [_f(M[m]["psnr"]) if m in M else "-" for m in methods] +
                                           [_f(100 * M["bidirectional"]["fail_fraction"], "{:.3f}")]) + " |")
        if len(gl) == 2:
            d = gl[0]["methods"]["bidirectional"]["psnr"] - gl[1]["methods"]["bidirectional"]["psnr"]
            lines += ["", f"PSNR drop of ours, diffuse -> glossy: {d:.2f} dB (triplet: glossy/triplet.png)."]
        lines.append("")
    if result.get("timing"):
        t = result["timing"]
        lines += [f"## Timing at {t['width']}x{t['height']} (same run)", "",
                  "| what | ms (median) | min | max |", "|---|---|---|---|",
                  f"| B-frame (bidirectional, n={t['n']}, {t['max_px']:.1f} px) | {t['bframe_ms']:.2f} | {t['bframe_ms_min']:.2f} | {t['bframe_ms_max']:.2f} |",
                  f"| RRF I-frame (render_timed total, {t['rrf_repeats']} runs) | {t['rrf_iframe_ms']:.1f} | "
                  f"{t['rrf_iframe_stats_ms']['total']['min']:.1f} | {t['rrf_iframe_stats_ms']['total']['max']:.1f} |",
                  f"| path-traced reference ({t['reference_spp']} spp, {t['reference_runs']} run(s)) | {t['reference_ms']:.0f} | "
                  f"{t['reference_ms_min']:.0f} | {t['reference_ms_max']:.0f} |",
                  "", f"B-frame / I-frame = {100 * t['ratio_vs_rrf']:.2f}%; B-frame / reference = {100 * t['ratio_vs_reference']:.4f}%.", ""]
    if result.get("targets"):
        lines += ["## Targets (reported, not asserted)", "", "| case | target | value | met |", "|---|---|---|---|"]
        for t in result["targets"]:
            lines.append(f"| {t['case']} | {t['target']} | {t['value']:.3f} {t['unit']} | {'yes' if t['met'] else '**no**'} |")
        lines.append("")
    return "\n".join(lines)


def write_csv(path, rows: list[dict]) -> None:
    import csv

    from frames.atomic import write_atomic

    keys = list(dict.fromkeys(k for r in rows for k in r))

    def _write(tmp):
        with open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            for r in rows:
                w.writerow({k: r.get(k) for k in keys})

    write_atomic(path, _write, suffix=".csv")


def _save_fig(fig, path) -> None:
    import matplotlib.pyplot as plt

    from frames.atomic import write_atomic

    write_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight"), suffix=".png")
    plt.close(fig)


def _png(path, img_uint8) -> None:
    import imageio.v3 as iio

    from frames.atomic import write_atomic

    write_atomic(path, lambda tmp: iio.imwrite(tmp, img_uint8, extension=".png"), suffix=".png")


def glossy_triplet(folder, images: dict, title: str, prefix: str = "") -> dict:
    """ground truth / ours / error (|sRGB difference|, max over channels) as PNGs and one figure."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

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
        _png(p, img)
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
    _save_fig(fig, p)
    files[f"{prefix}triplet"] = str(p)
    return files


def make_plots(folder, result: dict) -> dict:
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    folder = Path(folder)
    cases = [c for c in result["summary"] if c["scenario"] != "light"]
    if not cases:
        return {}
    methods = list(dict.fromkeys(m for c in cases for m in c["methods"]))
    color = {m: f"C{i}" for i, m in enumerate(methods)}
    scen = list(dict.fromkeys(c["scenario"] for c in cases))
    speeds = list(dict.fromkeys(c["speed"] for c in cases))
    files = {}

    # PSNR vs n, one panel per scenario x speed.
    fig, axes = plt.subplots(len(scen), len(speeds), figsize=(4 * len(speeds), 3.2 * len(scen)), squeeze=False, sharey=True)
    for i, sc in enumerate(scen):
        for j, sp in enumerate(speeds):
            a = axes[i][j]
            cs = sorted([c for c in cases if c["scenario"] == sc and c["speed"] == sp], key=lambda c: c["n"])
            for m in methods:
                pts = [(c["n"], c["methods"][m]["psnr"]) for c in cs if m in c["methods"]]
                if pts:
                    a.plot(*zip(*pts), "o-", color=color[m], label=m)
            px = cs[0]["max_px"] if cs else float("nan")
            a.set_title(f"{sc} / {sp} ({px:.1f} px)")
            a.set_xscale("log", base=2)
            a.set_xlabel("n")
            a.grid(alpha=0.3)
            if j == 0:
                a.set_ylabel("PSNR (dB)")
    axes[0][0].legend(fontsize=8)
    p = folder / "psnr_vs_n.png"
    _save_fig(fig, p)
    files["psnr_vs_n"] = str(p)

    ns = sorted({c["n"] for c in cases})
    n_ref = result["target_n"] if result["target_n"] in ns else ns[len(ns) // 2]
    # PSNR vs speed (measured max displacement), one panel per scenario, at n_ref.
    fig, axes = plt.subplots(1, len(scen), figsize=(4.5 * len(scen), 3.5), squeeze=False, sharey=True)
    for a, sc in zip(axes[0], scen):
        cs = sorted([c for c in cases if c["scenario"] == sc and c["n"] == n_ref], key=lambda c: c["max_px"])
        for m in methods:
            pts = [(c["max_px"], c["methods"][m]["psnr"]) for c in cs if m in c["methods"]]
            if pts:
                a.plot(*zip(*pts), "o-", color=color[m], label=m)
        a.set_xscale("log")
        a.set_title(f"{sc}, n = {n_ref}")
        a.set_xlabel("max displacement between I-frames (px)")
        a.grid(alpha=0.3)
    axes[0][0].set_ylabel("PSNR (dB)")
    axes[0][0].legend(fontsize=8)
    p = folder / "psnr_vs_speed.png"
    _save_fig(fig, p)
    files["psnr_vs_speed"] = str(p)

    # PSNR vs ms: every case at n_ref (small), the mean per method (large); ablation variants too.
    fig, a = plt.subplots(figsize=(6, 4.2))
    for m in methods:
        pts = [(c["methods"][m]["ms"], c["methods"][m]["psnr"]) for c in cases if c["n"] == n_ref and m in c["methods"]]
        if pts:
            x, y = zip(*pts)
            a.scatter(x, y, s=12, color=color[m], alpha=0.4)
            a.scatter([np.median(x)], [np.mean(y)], s=80, color=color[m], edgecolor="k", label=m)
    ab = result.get("ablation") or []
    abn = [r for r in ab if r["n"] == n_ref]
    for v in dict.fromkeys(r["variant"] for r in abn):
        rs = [r for r in abn if r["variant"] == v]
        x, y = float(np.median([r["ms"] for r in rs])), float(np.mean([r["psnr"] for r in rs]))
        a.scatter([x], [y], marker="x", color="k", s=25)
        a.annotate(v, (x, y), fontsize=6, xytext=(3, 3), textcoords="offset points")
    a.set_xscale("log")
    a.set_xlabel("ms per B-frame (median)")
    a.set_ylabel("PSNR (dB)")
    a.set_title(f"quality vs cost, n = {n_ref} (x: seed ablation)")
    a.grid(alpha=0.3)
    a.legend(fontsize=8)
    p = folder / "psnr_vs_ms.png"
    _save_fig(fig, p)
    files["psnr_vs_ms"] = str(p)

    # Fail fraction vs speed (methods with a fail mask).
    fig, axes = plt.subplots(1, len(scen), figsize=(4.5 * len(scen), 3.5), squeeze=False, sharey=True)
    for a, sc in zip(axes[0], scen):
        for m in ("bidirectional", "reverse", "splat"):
            for n, ls in zip(ns, ("-", "--", ":", "-.")):
                cs = sorted([c for c in cases if c["scenario"] == sc and c["n"] == n and m in c["methods"]], key=lambda c: c["max_px"])
                if cs and (m == "bidirectional" or n == n_ref):
                    a.plot([c["max_px"] for c in cs], [100 * c["methods"][m]["fail_fraction"] for c in cs], "o" + ls,
                           color=color.get(m, "k"), label=f"{m} n={n}", ms=4)
        a.set_xscale("log")
        a.set_yscale("symlog", linthresh=0.01)
        a.set_title(sc)
        a.set_xlabel("max displacement between I-frames (px)")
        a.grid(alpha=0.3)
    axes[0][0].set_ylabel("fail fraction (%)")
    axes[0][0].legend(fontsize=7)
    p = folder / "fail_vs_speed.png"
    _save_fig(fig, p)
    files["fail_vs_speed"] = str(p)
    return files


def _jsonable(obj):
    import math

    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else (1e300 if obj > 0 else -1e300)
    return obj


# --------------------------------------------------------------------------------------------------
# The benchmark
# --------------------------------------------------------------------------------------------------

def run_bench(cfg, out_dir=None, log=print) -> dict:
    """Run everything ``cfg.bench`` asks for and write the outputs into ``out_dir`` (default bench.out_dir)."""
    import time
    from pathlib import Path

    import jax

    from experiments.animate import obtain_model
    from experiments.common import init_backend, load_scene_from_config, package_versions, resolved_config
    from frames.atomic import write_atomic, write_json_atomic

    t_start = time.perf_counter()
    b = cfg.bench
    for key in ("ns", "ablation_ns"):
        for n in b[key]:
            if int(n) < 2:
                raise ValueError(f"bench.{key}: every n must be >= 2 (at least one B-frame), got {n}")
    if int(b.repeats) < 1:
        raise ValueError(f"bench.repeats must be >= 1, got {b.repeats}")
    for k, v in b.speeds.items():
        if not float(v) > 0:
            raise ValueError(f"bench.speeds.{k} must be > 0 px, got {v}")
    out = Path(out_dir or b.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    info = init_backend(cfg)
    scene = load_scene_from_config(cfg.scene)
    model, _, model_dir = obtain_model(cfg, scene)
    log(f"scene {scene.name} {cfg.camera.width}x{cfg.camera.height}, backend {info.variant}, JAX {jax.default_backend()}, "
        f"model {model_dir} ({model.num_leaves} partitions)")
    timings = {}
    t = time.perf_counter()
    rows, cases, keep = run_scenarios(cfg, scene, model, log)
    timings["scenarios_s"] = time.perf_counter() - t
    t = time.perf_counter()
    ablation = run_ablation(cfg, keep) if b.ablation else []
    timings["ablation_s"] = time.perf_counter() - t
    t = time.perf_counter()
    glossy, glossy_files = run_glossy(cfg, out, scene, model, log) if b.glossy else ([], {})
    timings["glossy_s"] = time.perf_counter() - t
    t = time.perf_counter()
    timing = run_timing(cfg, scene, model, cases, log) if b.timing else None
    timings["timing_s"] = time.perf_counter() - t
    target_speed = "moderate" if "moderate" in b.run_speeds else str(b.run_speeds[0])
    target_n = 4 if 4 in [int(n) for n in b.ns] else int(b.ns[0])
    result = {
        "info": {"scene": scene.name, "width": int(cfg.camera.width), "height": int(cfg.camera.height),
                 "backend": info.variant, "jax_backend": jax.default_backend(), "jax_devices": [str(d) for d in jax.devices()],
                 "model_dir": model_dir, "num_partitions": int(model.num_leaves), "num_params": int(model.num_params),
                 "repeats": int(b.repeats)},
        "target_speed": target_speed, "target_n": target_n,
        "cases": cases, "rows": rows, "summary": case_summary(rows), "ablation": ablation, "glossy": glossy,
        "glossy_summary": case_summary(glossy) if glossy else [], "timing": timing,
        "targets": check_targets(rows, timing, target_speed, target_n),
        "config": resolved_config(cfg), "versions": package_versions(),
    }
    files = {"results.json": str(out / "results.json"), "results.csv": str(out / "results.csv"),
             "summary.md": str(out / "summary.md"), **glossy_files}
    if b.plots:
        files.update(make_plots(out / "plots", result))
    timings["total_s"] = time.perf_counter() - t_start
    result["files"], result["runtime"] = files, timings
    md = markdown_summary(result) + f"\nRuntime {timings['total_s']:.0f} s.\n"
    write_json_atomic(out / "results.json", _jsonable(result))
    csv_rows = ([{"table": "main", **r} for r in rows] + [{"table": "ablation", **r} for r in ablation]
                + [{"table": "glossy", **r} for r in glossy] + ([{"table": "timing", **r} for r in timing["bframe_rows"]] if timing else []))
    write_csv(out / "results.csv", csv_rows)
    write_atomic(out / "summary.md", lambda tmp: open(tmp, "w").write(md), suffix=".md")
    log(md)
    log(f"wrote {out} in {timings['total_s']:.0f} s")
    return result


def check_bench_overrides(argv: list[str]) -> None:
    """One-line errors for bad overrides: ``bench.*`` against this module's schema, the rest as every entry point."""
    from omegaconf import OmegaConf

    bench = [a for a in argv if a.lstrip("+~").startswith("bench.") and "=" in a]
    check_overrides([a for a in argv if a not in bench])
    schema = OmegaConf.structured(BenchSection)
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        parsed = OverridesParser.create().parse_overrides(bench)
    except Exception as exc:
        print(f"error: bad override: {' '.join(str(exc).split())[:300]}", file=sys.stderr)
        sys.exit(2)
    for ov in parsed:
        key = ov.key_or_group[len("bench."):]
        if key.split(".")[0] not in schema:
            print(f"error: unknown config key 'bench.{key}'", file=sys.stderr)
            sys.exit(2)
        if not ov.is_sweep_override() and "." not in key:
            try:
                OmegaConf.update(schema, key, ov.value(), merge=False)
            except Exception as exc:
                print(f"error: bad value for bench.{key}: {(str(exc).strip().splitlines() or ['?'])[0]}", file=sys.stderr)
                sys.exit(2)


@hydra.main(config_path="../configs", config_name="bench_reproject", version_base=None)
@one_line_errors
def main(cfg) -> None:
    from hydra.core.hydra_config import HydraConfig

    run_bench(cfg, HydraConfig.get().runtime.output_dir)


if __name__ == "__main__":
    check_bench_overrides(sys.argv[1:])
    main()
