"""Benchmark of B-frame reprojection against frames rendered at t + alpha, the library body of
``python -m experiments.bench_reproject [bench.ns=[2,4] bench.speeds={slow:3} camera.width=.. ...]``
(tables and plots: ``bench.reproject_report``).

Ground truth: the deterministic RRF renderer (direct light by shadow rays + RRF indirect; no Monte
Carlo noise, so PSNR measures reprojection error only) renders the I-frames at t and t + 1 and every
frame at t + alpha (alpha = k / n) with the camera, the movable object and the light at their
interpolated poses (``rrf.scene.motion.state_at``, u = alpha over one I-frame interval). I-frame flows
come from ``rrf.scene.motion.flows_between``. The model is the command's (``CommandEnv.obtain_model``: the model cache,
per config); its accuracy does not matter here because I-frames and ground truth share the renderer.

Scenarios (light fixed, diffuse ``cornell_box``): ``camera`` (the camera translates sideways, up and
forward while turning), ``object`` (the scene's movable object slides and turns about its centre) and
``both``. Each runs at the speeds of ``bench.speeds``: the target maximum screen displacement between
the two I-frames in pixels at ``bench.speed_reference_width`` (256) px, scaled with the frame width;
the motion's amplitude is calibrated to it from the flows and the measured displacement is reported.

Methods, in one harness (``reproject.evaluate.method_outputs``): the bidirectional
method (``reproject.interpolate``), the same with ``SearchParams(fill="farther")``, and every baseline of
``reproject.baselines``: reverse reprojection, forward splatting, cross-fade, ffmpeg minterpolate (skipped
when no ffmpeg is found). Rows per B-frame: PSNR, FLIP, relMSE, fail fraction, ms (median of
``bench.repeats`` runs after a warm-up, min, max), and diagnostics: PSNR off geometric edges, PSNR inside
(also off a screen-border band), the error shares there. An anti-aliased variant renders the colour
supersampled (``bench.aa_supersample``). Also: an initialisation ablation (every on/off combination of plain / dual / latest
seeds), the glossy-highlight limitation (``cornell_glossy`` under a moving light, camera fixed, against
the diffuse scene under the same light motion, with a ground truth / ours / error PNG triplet), and a
timing comparison at ``bench.timing_size``: one B-frame against an RRF I-frame (``render_timed``) and a
path-traced reference (``render_reference``) of the same size, measured in the same run.

Outputs in the run directory (``bench.out_dir``, Hydra's run dir): results.json (rows, summary,
targets, resolved config, package versions, backend), results.csv, summary.md (also printed), plots/
and glossy/. Every file is written atomically.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

from bench.env import CommandEnv
from report.provenance import plain
from report.tables import write_csv
from frames.atomic import write_atomic, write_json_atomic
from frames.timing import flat_summary
from reproject.evaluate import METHODS as EVALUATE_METHODS, VARIANTS, method_outputs

SCENARIOS = ("camera", "object", "both")
METHODS = EVALUATE_METHODS + VARIANTS
INIT_FLAGS = ("plain", "dual", "latest")

# Motion directions per unit of amplitude s (world units); the motion runs from -s/2 to +s/2 about the
# scene's default camera and the object's rest pose, so every frame stays near the trained views.
CAM_ORIGIN_DIR = (1.0, 0.25, -0.5)  # sideways, up, forward
CAM_TARGET_DIR = (0.5, 0.1, 0.0)  # the target moves less: the camera also turns
OBJ_TRANSLATION_DIR = (-1.0, 0.0, 0.6)
OBJ_DEG_PER_UNIT = 60.0  # turn of the object about its centre per unit of amplitude


# --------------------------------------------------------------------------------------------------
# Scenes, motions, rendering
# --------------------------------------------------------------------------------------------------

def scenario_motion(scene, kind: str, s: float, width: int, height: int, light_path=None, *, camera_offset):
    """rrf.scene.motion.Motion of scenario ``kind`` (camera | object | both | light) at amplitude ``s``,
    centred on the scene's default camera moved by ``camera_offset`` (``bench.camera_offset``: off the exactly symmetric
    pose, whose diagonal rays pass through the wall seams). The light stays
    at the scene's default unless ``light_path`` = (start, end) world positions."""
    from rrf.scene.motion import Motion

    if kind not in SCENARIOS + ("light", "static"):
        raise ValueError(f"unknown scenario {kind!r}; choose from {', '.join(SCENARIOS)}")
    d = scene.defaults
    o, t, l = (np.asarray(v, np.float64) for v in (d.camera_origin, d.camera_target, d.light))
    o = o + np.asarray(camera_offset, np.float64)
    pair = lambda x, dx: (tuple(x - 0.5 * dx), tuple(x + 0.5 * dx))
    cam = kind in ("camera", "both")
    obj = kind in ("object", "both")
    if obj and not d.movable:
        raise ValueError(f"scene {scene.name} has no movable object (scene defaults .movable)")
    zero = np.zeros(3)
    return Motion(
        cam_origin=pair(o, s * np.asarray(CAM_ORIGIN_DIR) if cam else zero),
        cam_target=pair(t, s * np.asarray(CAM_TARGET_DIR) if cam else zero),
        light=(tuple(l), tuple(l)) if light_path is None else tuple(tuple(float(v) for v in x) for x in light_path),
        object_id=d.movable[0] if obj else None,
        object_translation=pair(zero, s * np.asarray(OBJ_TRANSLATION_DIR)) if obj else ((0.0,) * 3, (0.0,) * 3),
        object_angle_deg=(-0.5 * OBJ_DEG_PER_UNIT * s, 0.5 * OBJ_DEG_PER_UNIT * s) if obj else (0.0, 0.0),
        up=tuple(d.camera_up), fov=float(d.camera_fov), width=int(width), height=int(height),
    )


def rest_pivot(scene, object_id):
    """Rotation centre of ``object_id``: its bounding-box centre at the rest pose."""
    from rrf.scene.motion import object_pivot

    if object_id is None:
        return None
    scene.reset_poses()
    return object_pivot(scene, object_id)


def flow_stats(fwd, z0, bwd, z1) -> dict:
    """Screen displacement between two I-frames from their flows, px: max and 99th percentile over
    surface pixels (finite depth) of both directions, and the max over background pixels."""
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
    from rrf.scene.motion import apply_state, flows_between, state_at
    from rrf.scene.gbuffer import trace_gbuffer

    s0, s1 = state_at(motion, 0.0, pivot), state_at(motion, 1.0, pivot)
    p0 = apply_state(scene, s0)
    g0 = trace_gbuffer(scene, s0.camera).gbuffer
    p1 = apply_state(scene, s1)
    g1 = trace_gbuffer(scene, s1.camera).gbuffer
    fwd, bwd = flows_between(g0, s0, p0, g1, s1, p1)
    return flow_stats(fwd, g0.depth, bwd, g1.depth)


def calibrate(scene, kind: str, target_px: float, width: int, height: int, steps: int = 5, tol: float = 0.02,
              s0: float = 0.1, *, camera_offset) -> tuple[float, dict]:
    """Amplitude s whose max screen displacement is ``target_px`` (secant steps on s); (s, stats)."""
    pivot = rest_pivot(scene, scene.defaults.movable[0] if kind in ("object", "both") else None)
    meas = lambda s: measure_displacement(scene, scenario_motion(scene, kind, s, width, height, camera_offset=camera_offset), pivot)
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


def render_states(scene, model, motion, us, pivot, supersample: int = 1) -> list[dict]:
    """Frames at normalised times ``us`` from the RRF renderer (deterministic): per frame the state, the
    object poses, linear rgb, the pixel-centre G-buffer and the render time (ms).

    ``supersample`` > 1 renders the colour at that many samples per pixel side (a regular grid over
    the pixel) and box-filters it (an anti-aliased frame); the G-buffer (depth, flows, edge masks)
    stays the pixel-centre one of the frame's own size."""
    from rrf.scene.motion import apply_state, state_at
    from rrf.scene.camera import make_camera
    from rrf.scene.gbuffer import trace_gbuffer
    from rrf.realtime.renderer import render_frame

    ss = max(1, int(supersample))
    out = []
    for u in us:
        st = state_at(motion, float(u), pivot)
        poses = apply_state(scene, st)
        c = st.camera
        if ss == 1:
            fr = render_frame(scene, model, c, st.light[None])
            rgb, g = fr.rgb, fr.gbuffer
        else:
            big = make_camera(c.origin, c.target, c.up, c.fov, c.width * ss, c.height * ss)
            fr = render_frame(scene, model, big, st.light[None])
            rgb = fr.rgb.reshape(c.height, ss, c.width, ss, 3).mean(axis=(1, 3))
            g = trace_gbuffer(scene, c).gbuffer
        out.append({"state": st, "poses": poses, "rgb": rgb.astype("float32"), "gbuffer": g, "ms": fr.times_ms["total"]})
    scene.reset_poses()
    return out


def edge_mask(g) -> "np.ndarray":
    """Pixels next to a geometric discontinuity of G-buffer ``g`` (3x3 neighbourhood): another object,
    a depth jump (> 2% relative, or surface against background) or a crease (normals > ~25 deg apart).
    On a frame with one sample at each pixel centre these edges are aliased steps whose sub-pixel
    position no image-based method can recover exactly."""
    H, W = g.depth.shape
    oid = np.pad(g.object_id, 1, mode="edge")
    z = np.pad(np.where(np.isfinite(g.depth), g.depth, np.inf), 1, mode="edge")
    nrm = np.pad(g.normal, ((1, 1), (1, 1), (0, 0)), mode="edge")
    c_oid, c_z, c_n = oid[1:-1, 1:-1], z[1:-1, 1:-1], nrm[1:-1, 1:-1]
    m = np.zeros((H, W), bool)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di == dj == 0:
                continue
            sl = (slice(1 + di, 1 + di + H), slice(1 + dj, 1 + dj + W))
            zo = z[sl]
            fin = np.isfinite(zo) & np.isfinite(c_z)
            jump = np.where(fin, np.abs(zo - np.where(fin, c_z, 0)) > 0.02 * np.minimum(np.where(fin, zo, 1), np.where(fin, c_z, 1)),
                            np.isfinite(zo) != np.isfinite(c_z))
            crease = (nrm[sl] * c_n).sum(-1) < 0.9
            m |= (oid[sl] != c_oid) | jump | (crease & fin)
    return m


def border_mask(height: int, width: int, band: int) -> "np.ndarray":
    """Pixels within ``band`` px of the screen border (where content enters or leaves the screen)."""
    m = np.ones((height, width), bool)
    b = int(max(0, band))
    if 2 * b < height and 2 * b < width:
        m[b:height - b, b:width - b] = False
    return m


def case_frames(scene, model, motion, ns, pivot, supersample: int = 1) -> dict:
    """I-frames (with flows) at u = 0, 1 and ground truth at every alpha = k / n for n in ``ns``.

    Renders u = j / L, j = 0..L, L = lcm(ns), once: every k / n is one of them. Besides the frames:
    the flow statistics and, per ground-truth frame, its edge mask (``edge_mask``)."""
    import math

    from frames.exr import FrameBuffers
    from rrf.scene.motion import flows_between

    L = 1
    for n in ns:
        L = L * int(n) // math.gcd(L, int(n))
    r = render_states(scene, model, motion, [j / L for j in range(L + 1)], pivot, supersample)
    a, b = r[0], r[-1]
    fwd, bwd = flows_between(a["gbuffer"], a["state"], a["poses"], b["gbuffer"], b["state"], b["poses"])
    prev = FrameBuffers(a["rgb"], a["gbuffer"].depth, fwd, None)
    nxt = FrameBuffers(b["rgb"], b["gbuffer"].depth, None, bwd)
    gts = {int(n): [r[k * (L // int(n))]["rgb"] for k in range(1, int(n))] for n in ns}
    edges = {int(n): [edge_mask(r[k * (L // int(n))]["gbuffer"]) for k in range(1, int(n))] for n in ns}
    oids = {int(n): [r[k * (L // int(n))]["gbuffer"].object_id for k in range(1, int(n))] for n in ns}
    return {"prev": prev, "next": nxt, "gts": gts, "edges": edges, "object_ids": oids, "supersample": int(supersample),
            "flow": flow_stats(fwd, a["gbuffer"].depth, bwd, b["gbuffer"].depth), "render_ms": [x["ms"] for x in r]}


# --------------------------------------------------------------------------------------------------
# Evaluation
# --------------------------------------------------------------------------------------------------

def search_params(reproject_cfg, **override):
    """(SearchParams, fallback name) of a ``reproject`` config section, fields in ``override`` replaced."""
    from reproject.params import SearchParams
    from reproject.run import params_from_config

    kwargs, fallback = params_from_config(plain(reproject_cfg))
    kwargs.update(override)
    return SearchParams(**kwargs), fallback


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


def masked_psnr(x, ref, mask) -> float | None:
    """PSNR (dB, sRGB clamped, as frames.metrics.psnr) over the pixels where ``mask`` is True."""
    from frames.metrics import srgb_encode

    if not mask.any():
        return None
    se = ((srgb_encode(x) - srgb_encode(ref)) ** 2).mean(-1)
    mse = float(se[mask].mean())
    return 100.0 if mse <= 1e-10 else float(-10.0 * np.log10(mse))


def frame_metrics(rgb, gt, fail, edges, border, with_flip: bool) -> dict:
    """Full-frame PSNR / FLIP / relMSE / fail fraction, and the diagnostics: PSNR off geometric edges
    (``edges``), PSNR inside (off edges and off the screen-border band ``border``), and the shares of
    the squared sRGB error on edges and on the border band."""
    from frames.metrics import flip, psnr, relmse, srgb_encode

    rgb = np.asarray(rgb, np.float32)
    se = ((srgb_encode(rgb) - srgb_encode(gt)) ** 2).mean(-1)
    tot = float(se.sum())
    inner = ~edges & ~border
    return {
        "psnr": psnr(rgb, gt), "flip": flip(rgb, gt) if with_flip else None, "relmse": relmse(rgb, gt),
        "fail_fraction": float(np.mean(fail)), "fail_fraction_inner": float(np.mean(fail[~border])) if (~border).any() else None,
        "psnr_off_edges": masked_psnr(rgb, gt, ~edges), "psnr_inner": masked_psnr(rgb, gt, inner),
        "edge_error_share": float(se[edges].sum() / tot) if tot > 0 else 0.0,
        "border_error_share": float(se[border & ~edges].sum() / tot) if tot > 0 else 0.0,
        "edge_fraction": float(edges.mean()),
    }


def evaluate_case(frames: dict, n: int, params, methods, repeats: int, with_flip: bool, meta: dict,
                  keep_images: bool = False):
    """Rows (one per method and k) of one case; with ``keep_images`` also the method outputs."""
    out = method_outputs(frames["prev"], frames["next"], n, params, methods, repeats)
    H, W = frames["prev"].depth.shape
    band = int(np.ceil(frames["flow"]["max_px"])) + 1
    border = border_mask(H, W, band)
    rows = []
    for m, per_k in out.items():
        for k, f in enumerate(per_k, start=1):
            gt = frames["gts"][n][k - 1]
            rows.append({**meta, "n": int(n), "method": m, "k": k, "alpha": k / n, "border_band_px": band,
                         **frame_metrics(f["rgb"], gt, f["fail"], frames["edges"][n][k - 1], border, with_flip),
                         **flat_summary(f["ms"], "ms")})
    return (rows, out) if keep_images else rows


def run_scenarios(cfg, scene, model, log=print, supersample: int = 1, speeds=None, ns=None, amplitudes=None,
                  keep_case=None) -> tuple[list[dict], list[dict], dict]:
    """(per-B-frame rows, case records, frames of case ``keep_case`` = (scenario, speed)) for every
    scenario x speed x n. ``amplitudes`` {(scenario, speed): s} reuses calibrated motions."""
    b = cfg.bench
    W, H = int(cfg.camera.width), int(cfg.camera.height)
    px_scale = W / float(b.speed_reference_width)
    params = search_params(cfg.reproject)[0]
    methods = _methods(b)
    eval_ns = [int(n) for n in (ns if ns is not None else b.ns)]
    render_ns = sorted(set(eval_ns) | ({int(n) for n in b.ablation_ns} if keep_case else set()))
    rows, cases, keep = [], [], {}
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
            pivot = rest_pivot(scene, motion.object_id)
            fr = case_frames(scene, model, motion, render_ns, pivot, supersample)
            case = {"scenario": kind, "speed": speed, "target_px": tgt, "amplitude": s, "width": W, "height": H,
                    "supersample": int(supersample), **{f"flow_{k}": v for k, v in fr["flow"].items()},
                    "render_ms_median": float(sorted(fr["render_ms"])[len(fr["render_ms"]) // 2])}
            cases.append(case)
            log(f"[{kind}/{speed}{' AA x%d' % supersample if supersample > 1 else ''}] amplitude {s:.4f}: max displacement "
                f"{fr['flow']['max_px']:.2f} px (target {tgt:.2f}, p99 {fr['flow']['p99_px']:.2f})")
            meta = {k: case[k] for k in ("scenario", "speed", "target_px", "amplitude", "width", "height", "supersample")}
            meta["max_px"] = fr["flow"]["max_px"]
            for n in eval_ns:
                rows += evaluate_case(fr, n, params, methods, int(b.repeats), bool(b.flip), meta)
            if keep_case is not None and (kind, speed) == tuple(keep_case):
                keep = {"frames": fr, "meta": meta}
    return rows, cases, keep


def run_ablation(cfg, keep: dict) -> list[dict]:
    """The bidirectional method with every on/off combination of its seeds (plain, dual, latest)."""
    b = cfg.bench
    if not keep:
        return []
    fr, meta = keep["frames"], keep["meta"]
    rows = []
    for n in (int(n) for n in b.ablation_ns):
        for name, flags in init_variants().items():
            rs = evaluate_case(fr, n, search_params(cfg.reproject, **flags)[0], ["bidirectional"], int(b.repeats), False, meta)
            rows += [{**r, "variant": name, **{f"init_{f}": bool(flags[f]) for f in INIT_FLAGS}} for r in rs]
    return rows


def _scene_cfg(cfg, name: str, run_dir=None):
    from omegaconf import OmegaConf, open_dict

    c = OmegaConf.merge(cfg, {"scene": {"name": name, "path": None, "light_box": None, "camera_box": None,
                                        "target_box": None}})
    with open_dict(c):
        c.run_dir = run_dir
    return c


def run_glossy(cfg, out_dir, main_scene, main_model, env: CommandEnv, log=print) -> tuple[list[dict], dict]:
    """The moving-light limitation: glossy scene vs the diffuse scene under the same light motion."""
    b = cfg.bench
    W, H = int(cfg.camera.width), int(cfg.camera.height)
    n = int(b.glossy_n)
    params = search_params(cfg.reproject)[0]
    methods = [m for m in _methods(b)]
    rows, images, loaded = [], {}, {}
    for name in (b.glossy_compare_scene, b.glossy_scene):
        if name == main_scene.name:
            loaded[name] = (main_scene, main_model)
        else:
            gcfg = _scene_cfg(cfg, name, b.glossy_run_dir if name == b.glossy_scene else None)
            scene = env.load_scene(gcfg.scene)
            loaded[name] = (scene, env.obtain_model(gcfg, scene)[0])
    gscene = loaded[b.glossy_scene][0]
    glossy_names = [o for o, g in zip(gscene.object_ids, gscene.glossy) if g]
    for name in (b.glossy_compare_scene, b.glossy_scene):
        scene, model = loaded[name]
        motion = scenario_motion(scene, "light", 0.0, W, H, light_path=(list(b.glossy_light_start), list(b.glossy_light_end)),
                                 camera_offset=list(b.camera_offset))
        fr = case_frames(scene, model, motion, [n], None)
        sweep = float(np.linalg.norm(np.subtract(list(b.glossy_light_end), list(b.glossy_light_start))))
        meta = {"scenario": "light", "speed": f"light {sweep:.2g} units", "scene": name,
                "glossy": bool(scene.glossy.any()), "target_px": 0.0, "amplitude": sweep,
                "width": W, "height": H, "supersample": 1, "max_px": fr["flow"]["max_px"]}
        rs, outs = evaluate_case(fr, n, params, methods, int(b.repeats), bool(b.flip), meta, keep_images=True)
        # PSNR on the pixels of the objects that are glossy in the glossy scene (the same geometry in both).
        idx = [scene.object_ids.index(o) for o in glossy_names if o in scene.object_ids]
        for r in rs:
            mask = np.isin(fr["object_ids"][n][r["k"] - 1], idx)
            r["psnr_glossy_objects"] = masked_psnr(outs[r["method"]][r["k"] - 1]["rgb"], fr["gts"][n][r["k"] - 1], mask)
            r["glossy_objects"] = ",".join(glossy_names)
        rows += rs
        k = n // 2
        images[name] = {"gt": fr["gts"][n][k - 1], "ours": outs["bidirectional"][k - 1]["rgb"], "alpha": k / n}
        ours = [r for r in rs if r["method"] == "bidirectional"]
        log(f"[light/{name}] bidirectional: PSNR {np.mean([r['psnr'] for r in ours]):.2f} dB, on "
            f"{'/'.join(glossy_names)} {np.mean([r['psnr_glossy_objects'] for r in ours]):.2f} dB")
    files = {}
    if b.plots:
        from bench.reproject_report import glossy_triplet

        files = glossy_triplet(Path(out_dir) / "glossy", images[b.glossy_scene], f"{b.glossy_scene}, light moving "
                               f"{list(b.glossy_light_start)} -> {list(b.glossy_light_end)}, camera fixed, "
                               f"alpha = {images[b.glossy_scene]['alpha']:g}")
        files.update(glossy_triplet(Path(out_dir) / "glossy", images[b.glossy_compare_scene],
                                    f"{b.glossy_compare_scene}, same light motion", prefix=f"{b.glossy_compare_scene}_"))
    return rows, files


def run_timing(cfg, scene, model, cases, log=print) -> dict:
    """One B-frame vs an RRF I-frame vs a path-traced reference, all at bench.timing_size, this run."""
    from rrf.scene.motion import apply_state, state_at
    from rrf.scene.reference import render_reference
    from rrf.realtime.renderer import render_timed

    b = cfg.bench
    S = int(b.timing_size)
    case = next((c for c in cases if c["scenario"] == b.timing_scenario and c["speed"] == b.timing_speed), None)
    if case is None:
        s, _ = calibrate(scene, b.timing_scenario, float(b.speeds[b.timing_speed]) * int(cfg.camera.width) / float(b.speed_reference_width),
                         int(cfg.camera.width), int(cfg.camera.height), int(b.calibrate_steps), float(b.calibrate_tolerance),
                         camera_offset=list(b.camera_offset))
    else:
        s = case["amplitude"]
    motion = scenario_motion(scene, b.timing_scenario, s, S, S, camera_offset=list(b.camera_offset))
    pivot = rest_pivot(scene, motion.object_id)
    n = int(b.timing_n)
    fr = case_frames(scene, model, motion, [n], pivot)
    meta = {"scenario": b.timing_scenario, "speed": b.timing_speed, "amplitude": s, "width": S, "height": S,
            "supersample": 1, "max_px": fr["flow"]["max_px"], "target_px": float(b.speeds[b.timing_speed]) * S / float(b.speed_reference_width)}
    brow = evaluate_case(fr, n, search_params(cfg.reproject)[0], ["bidirectional"], int(b.repeats), False, meta)
    b_ms = [r["ms"] for r in brow]
    limit = memory_limit(fr["prev"], fr["next"], n, search_params(cfg.reproject)[0], int(b.repeats))
    log(f"[timing {S}x{S}] per B-frame: dense kernel {limit['dense']['wall']['median']:.1f} ms, interval kernel "
        f"{limit['interval']['wall']['median']:.1f} ms; floor {limit['floor_ms']['numpy_copyto']:.2f} ms "
        f"({limit['bytes'] / 1e6:.1f} MB at {limit['bandwidth_gb_s']['numpy_copyto']:.1f} GB/s): ratio "
        f"{limit['ratio_to_floor']['dense']:.0f}x -> {limit['ratio_to_floor']['interval']:.0f}x")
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
        "memory_limit": limit, "dense_bframe_ms": limit["dense"]["wall"]["median"],
        "ratio_vs_rrf_dense": limit["dense"]["wall"]["median"] / rrf_ms,
    }
    log(f"[timing {S}x{S}] reference {ref_ms / 1e3:.1f} s; B/I-frame {100 * out['ratio_vs_rrf']:.2f}%, "
        f"B/reference {100 * out['ratio_vs_reference']:.4f}%")
    return out


def memory_limit(prev, nxt, n: int, params, repeats: int) -> dict:
    """The B-frame against its memory floor, this run: bytes it must touch (reproject.profile.bframe_bytes),
    copy bandwidth (jitted x + 0, numpy copyto; 64 MiB), per-B-frame wall / CPU ms of the dense one-frame
    kernel (before) and of the interval kernel (after) in interleaved rounds, their ratios to the floor
    (bytes / bandwidth), and the interval kernel's stages at alpha = 1/2 (reproject.profile.stage_times)."""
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


def jsonable(obj):
    """JSON-safe copy: dict keys as str, NaN as null, infinities as +-1e300."""
    import math

    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else (1e300 if obj > 0 else -1e300)
    return obj


# --------------------------------------------------------------------------------------------------
# The benchmark
# --------------------------------------------------------------------------------------------------

def run_bench(cfg, out_dir, env: CommandEnv, log=print) -> dict:
    """Run everything ``cfg.bench`` asks for and write the outputs into ``out_dir`` (default bench.out_dir)."""
    import jax

    from bench.reproject_report import case_summary, check_targets, make_plots, markdown_summary

    t_start = time.perf_counter()
    load_start = os.getloadavg()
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
    scene = env.load_scene(cfg.scene)
    model, _, model_dir = env.obtain_model(cfg, scene)
    log(f"scene {scene.name} {cfg.camera.width}x{cfg.camera.height}, backend {env.backend}, JAX {jax.default_backend()}, "
        f"model {model_dir} ({model.num_leaves} partitions)")
    timings = {}
    t = time.perf_counter()
    keep_case = (b.ablation_scenario, b.ablation_speed) if b.ablation else None
    rows, cases, keep = run_scenarios(cfg, scene, model, log, keep_case=keep_case)
    timings["scenarios_s"] = time.perf_counter() - t
    t = time.perf_counter()
    aa_rows, aa_cases = [], []
    if int(b.aa_supersample) > 1 and list(b.aa_speeds) and list(b.aa_ns):
        amps = {(c["scenario"], c["speed"]): c["amplitude"] for c in cases}
        aa_rows, aa_cases, _ = run_scenarios(cfg, scene, model, log, supersample=int(b.aa_supersample),
                                             speeds=list(b.aa_speeds), ns=list(b.aa_ns), amplitudes=amps)
    timings["aa_s"] = time.perf_counter() - t
    t = time.perf_counter()
    ablation = run_ablation(cfg, keep) if b.ablation else []
    timings["ablation_s"] = time.perf_counter() - t
    t = time.perf_counter()
    glossy, glossy_files = run_glossy(cfg, out, scene, model, env, log) if b.glossy else ([], {})
    timings["glossy_s"] = time.perf_counter() - t
    t = time.perf_counter()
    timing = run_timing(cfg, scene, model, cases, log) if b.timing else None
    timings["timing_s"] = time.perf_counter() - t
    target_speed = "moderate" if "moderate" in b.run_speeds else str(b.run_speeds[0])
    target_n = 4 if 4 in [int(n) for n in b.ns] else int(b.ns[0])
    result = {
        "info": {"scene": scene.name, "width": int(cfg.camera.width), "height": int(cfg.camera.height),
                 "backend": env.backend, "jax_backend": jax.default_backend(), "jax_devices": [str(d) for d in jax.devices()],
                 "model_dir": model_dir, "num_partitions": int(model.num_leaves), "num_params": int(model.num_params),
                 "repeats": int(b.repeats), "cpu_count": os.cpu_count(), "loadavg_start": list(load_start),
                 "loadavg_end": list(os.getloadavg())},
        "target_speed": target_speed, "target_n": target_n,
        "cases": cases, "rows": rows, "summary": case_summary(rows), "ablation": ablation, "glossy": glossy,
        "aa_cases": aa_cases, "aa_rows": aa_rows, "aa_summary": case_summary(aa_rows) if aa_rows else [],
        "glossy_summary": case_summary(glossy) if glossy else [], "timing": timing,
        "targets": check_targets(rows, timing, target_speed, target_n)
        + check_targets(rows, None, target_speed, target_n, label="farther fill ", method="bidirectional_farther")
        + (check_targets(aa_rows, None, target_speed, target_n, label=f"AA x{int(b.aa_supersample)} ") if aa_rows else []),
        **env.record,
    }
    files = {"results.json": str(out / "results.json"), "results.csv": str(out / "results.csv"),
             "summary.md": str(out / "summary.md"), **glossy_files}
    if b.plots:
        files.update(make_plots(out / "plots", result))
    timings["total_s"] = time.perf_counter() - t_start
    result["files"], result["runtime"] = files, timings
    md = markdown_summary(result) + f"\nRuntime {timings['total_s']:.0f} s.\n"
    write_json_atomic(out / "results.json", jsonable(result))
    csv_rows = ([{"table": "main", **r} for r in rows] + [{"table": "aa", **r} for r in aa_rows]
                + [{"table": "ablation", **r} for r in ablation]
                + [{"table": "glossy", **r} for r in glossy] + ([{"table": "timing", **r} for r in timing["bframe_rows"]] if timing else []))
    write_csv(out / "results.csv", csv_rows)
    write_atomic(out / "summary.md", lambda tmp: Path(tmp).write_text(md), suffix=".md")
    log(md)
    log(f"wrote {out} in {timings['total_s']:.0f} s")
    return result
