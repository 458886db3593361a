"""The RRF benchmark run, the library body of ``python -m experiments.bench_rrf``: per scene (models from
the command's model cache, missing ones trained now) test-split indirect relMSE beside the reference
noise, RRF evaluation GFLOP/s against jnp.dot and a dense MLP, equal-quality time against Mitsuba's
path tracer, training times per budget and the per-stage table; plus LM against Adam on one small
problem. The measurements are ``bench.rrf``'s, the report ``bench.rrf_report``'s. Targets are
reported, not asserted.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from frames.atomic import write_atomic, write_json_atomic
from report.provenance import machine, package_versions, plain, resolved_config


def _seed(base: int, *purpose: int) -> int:
    """A seed of its own for each purpose (a SeedSequence of the run's seed and the purpose's numbers)."""
    return int(np.random.SeedSequence([int(base), *purpose]).generate_state(1)[0] & 0x3FFFFFFF)


def xml_entry(path: str) -> dict:
    """A ``bench.xml_scenes`` entry: the XML path and its boxes from FILE.boxes.json beside it
    (``rrf.scene.sidecar.read_boxes_sidecar``; one-line errors for a missing file, a missing sidecar or a
    sidecar without the three boxes)."""
    from rrf.scene.sidecar import SceneError, boxes_sidecar, read_boxes_sidecar

    xml = Path(path)
    if not xml.is_file():
        raise ValueError(f"bench.xml_scenes: no such file {path}")
    try:
        boxes = read_boxes_sidecar(str(xml))
    except SceneError as exc:
        raise ValueError(f"bench.xml_scenes: {exc}") from None
    if boxes is None:
        raise ValueError(f"bench.xml_scenes: {path} needs its boxes in {boxes_sidecar(str(xml))} "
                         '({"light_box": [[..],[..]], "camera_box": .., "target_box": ..})')
    return {"name": "xml", "path": str(xml), **boxes}


def scene_entries(b) -> list[dict]:
    """bench.scenes (built-in names) then bench.xml_scenes (xml_entry), as scene config sections."""
    from rrf.scene.library import BUILTIN_SCENES, COMPLEX_SCENES

    known = BUILTIN_SCENES + COMPLEX_SCENES
    bad = [s for s in b.scenes if s not in known]
    if bad:
        raise ValueError(f"bench.scenes: unknown scene(s) {bad}; choose from {', '.join(known)} "
                         "(XML scenes: bench.xml_scenes=[FILE.xml])")
    return [{"name": s} for s in b.scenes] + [xml_entry(p) for p in (b.get("xml_scenes") or [])]


def with_movable(entry: dict, scene_movable, per_scene) -> dict:
    """An XML entry with its movable declarations (``movable``): ``per_scene[<file stem>]``
    (bench.xml_movable) when given, else the command line's ``scene.movable``; a built-in entry as it is."""
    if entry.get("name") != "xml":
        return entry
    from omegaconf import OmegaConf

    stem = Path(entry["path"]).stem
    decls = (per_scene or {}).get(stem, scene_movable)
    decls = OmegaConf.to_container(decls) if OmegaConf.is_config(decls) else decls
    return {**entry, "movable": [dict(d) for d in (decls or [])]}


def with_portals(entry: dict, scene_portals) -> dict:
    """An XML entry with the command line's ``scene.portals`` (rrf.scene.portals) when given (None:
    the scene's sidecar decides; []: none); a built-in entry as it is."""
    if entry.get("name") != "xml" or scene_portals is None:
        return entry
    from omegaconf import OmegaConf

    return {**entry, "portals": OmegaConf.to_container(scene_portals) if OmegaConf.is_config(scene_portals) else scene_portals}


def with_lights(entry: dict, scene_cfg) -> dict:
    """An XML entry with the command line's ``scene.movable_lights`` and ``scene.light_boxes``
    (rrf.scene.point_lights; ``light_boxes`` unset: the sidecar's, already in the entry); a built-in
    entry as it is."""
    if entry.get("name") != "xml":
        return entry
    from omegaconf import OmegaConf

    plain = lambda v: OmegaConf.to_container(v) if OmegaConf.is_config(v) else v  # noqa: E731
    out = {**entry, "movable_lights": plain(scene_cfg.get("movable_lights"))}
    if scene_cfg.get("light_boxes"):
        out["light_boxes"] = plain(scene_cfg.get("light_boxes"))
    return out


def budget_config(cfg, scene_name: str, budget: str, entry: dict | None = None):
    """A copy of cfg for one scene and training budget: ``default`` keeps the run's own training
    sections; another budget merges its data, model, partition and train sections from
    ``bench.budget_sections.<budget>`` (composed by Hydra: configs/bench_rrf.yaml). ``entry``: an
    XML scene's section (xml_entry); the command line's scene.fov_range applies to every scene
    without one of its own."""
    from omegaconf import OmegaConf

    c = cfg.copy()
    c.scene.name = scene_name
    c.scene.path = None
    c.scene.light_box = c.scene.camera_box = c.scene.target_box = None
    if entry is not None and entry.get("name") == "xml":
        for k in ("path", "light_box", "camera_box", "target_box"):
            c.scene[k] = entry[k]
        if entry.get("light_boxes"):  # the model cache's key holds them (rrf.realtime.runs)
            c.scene.light_boxes = entry["light_boxes"]
        if entry.get("fov_range") is not None:
            c.scene.fov_range = entry["fov_range"]
        if entry.get("movable") is not None:
            c.scene = OmegaConf.merge(c.scene, {"movable": entry["movable"]})  # validated as scene.movable
    if budget != "default":
        sections = cfg.bench.get("budget_sections") or {}
        if budget not in sections:
            raise ValueError(f"bench.budgets: unknown budget {budget!r}; choose from default, {', '.join(sections)}")
        for key in ("data", "model", "partition", "train"):
            if key in sections[budget]:
                c[key] = OmegaConf.merge(c[key], sections[budget][key])
    return c


def _training_record(metrics: dict, loaded: bool) -> dict:
    keys = ("num_partitions", "num_params", "model_bytes", "datagen_s", "datagen_wall_s", "train_s",
            "val_relmse_indirect", "test_relmse_indirect", "spp", "hidden", "optimizer", "attributes")
    rec = {k: metrics.get(k) for k in keys}
    rec["views_train"] = (metrics.get("views") or {}).get("train")
    rec["samples_train"] = (metrics.get("samples") or {}).get("train")
    rec["loaded_from_cache"] = bool(loaded)
    # datagen_s sums the shards' generation times when they were made; a much shorter wall time
    # means the shards came from the dataset cache when this model was trained.
    rec["data_was_cached"] = bool(metrics.get("datagen_wall_s", 0) < 0.5 * metrics.get("datagen_s", 0))
    rec["rounds"] = len((metrics.get("fit_report") or {}).get("rounds") or [])
    rec["coverage"] = (metrics.get("coverage") or {}).get("train")  # absent in models trained before it
    rec["leaves_stopped_by"] = metrics.get("leaves_stopped_by") or {}  # likewise
    return rec


def obtain(cfg_b, scene):
    """(model, metrics, run_dir, loaded) through the command's model cache
    (``rrf.realtime.from_config.obtain_model``, keyed by the training config sections and the scene
    fingerprint); ``loaded``: it was in the cache."""
    from rrf.realtime.from_config import obtain_model
    from rrf.realtime.runs import model_dir_for
    from rrf.realtime.training import MODEL_FILE

    d = Path(model_dir_for(plain(cfg_b), scene.fingerprint))
    loaded = (d / MODEL_FILE).exists() and (d / "metrics.json").exists()
    model, metrics, run_dir = obtain_model(cfg_b, scene)
    return model, metrics, run_dir, loaded


def entry_scene(entry: dict):
    """The scene of a ``scene_entries`` entry; an XML one with the entry's movable objects declared
    (``with_movable``; an area light on a movable shape moves with it), a built-in one as it is."""
    from rrf.scene.lights import with_movable_shapes
    from rrf.scene.load import load_scene
    from rrf.scene.poses import declare

    if entry["name"] == "xml":
        scene = load_scene("xml", entry["path"], entry["light_box"], entry["camera_box"], entry["target_box"],
                           portals=entry.get("portals"), movable_lights=entry.get("movable_lights"),
                           light_boxes=entry.get("light_boxes"))
        if entry.get("movable"):
            declare(scene, entry["movable"])
            scene.lights = with_movable_shapes(scene.lights, scene.movable)
        return scene
    return load_scene(entry["name"])


@dataclass(frozen=True)
class SceneModels:
    """The models of one scene: per training budget its training record (``_training_record``) and
    run directory; the last budget's model and config are the ones measured."""
    training: dict
    model_dirs: dict
    main_budget: str
    main_cfg: Any
    model: Any


def scene_models(cfg, entry: dict, scene, log) -> SceneModels:
    """The model of every ``bench.budgets`` budget (``obtain``: the model cache, or trained now)."""
    training, model_dirs = {}, {}
    model = main_cfg = main_budget = None
    for budget in cfg.bench.budgets:
        cfg_b = budget_config(cfg, entry["name"], budget, entry)
        log(f"[{scene.name}] model for budget {budget}")
        model, metrics, run_dir, loaded = obtain(cfg_b, scene)
        training[budget] = _training_record(metrics, loaded)
        model_dirs[budget] = run_dir
        main_cfg, main_budget = cfg_b, budget
    return SceneModels(training, model_dirs, main_budget, main_cfg, model)


def test_split_errors(cfg, main_cfg, scene, model, log) -> dict:
    """The ``errors`` record: test-split indirect relMSE on samples and on full images at the test
    poses (``bench.test_image_size``), each beside the reference's own noise."""
    from bench import rrf as bench
    from rrf.realtime.training import design_matrix
    from rrf.scene.training_data import generate_split, spec_from_config, spec_views

    b, name = cfg.bench, scene.name
    spec = spec_from_config(main_cfg.data, int(main_cfg.seed), main_cfg.scene.get("fov_range"))
    test = generate_split(scene, spec, "test", main_cfg.data.cache_dir, progress=False)
    views = spec_views(scene, spec, "test")
    log(f"[{name}] test-split errors: {len(views)} views, {test.size} samples, references at {spec.spp} spp")
    samples = bench.test_split_sample_errors(scene, model, test, design_matrix(test, model.attributes), views, spec.spp,
                                             seed=_seed(cfg.seed, 1, len(name)))
    size = int(min(b.test_image_size, cfg.camera.width, cfg.camera.height))
    images = bench.test_image_errors(scene, model, bench.resized_views(views, size, size), spec.spp,
                                     (_seed(cfg.seed, 2, len(name)), _seed(cfg.seed, 3, len(name))))
    return {"target": float(b.targets.get(name, float("nan"))), "samples": samples, "images": images}


def user_split_and_seams(cfg, main_cfg, scene, model, log, out_dir: Path | None) -> tuple[dict, dict]:
    """(``user_split``, ``seams``): the user-like split (random light, camera and fov configurations
    from their own stream) and the seam figure (``bench.seams``) at its first configuration."""
    from bench import seams
    from rrf.scene.training_data import user_views

    u, name = cfg.bench.user_split, scene.name
    rec = user_split(scene, model, main_cfg, u, _seed(cfg.seed, 6, len(name)), log, name, out_dir)
    sv = user_views(scene, 1, int(u.width), int(u.height), int(main_cfg.seed), main_cfg.scene.get("fov_range"))
    return rec, seams.bench_seams(scene, model, sv, int(u.reference_spp), _seed(cfg.seed, 7, len(name)), log,
                                  name, out_dir, cache_dir=u.cache_dir or None)


@dataclass(frozen=True)
class StageTiming:
    """Per-stage timing at the benchmark size (default camera and light): the camera, light position
    and warmed frame that the rates and the equal-quality comparison reuse, the stage times (ms
    summaries) in motion and of the warmed view, leaf blending's cost (None when the renderer does
    not blend) and the ``stages`` record."""
    camera: Any
    light: np.ndarray
    frame: Any
    moving: dict
    warmed: dict
    blend_cost: dict | None
    record: dict


def stage_timing(cfg, scene, model, log) -> StageTiming:
    """Frames in motion (camera, light and object move: new hit pixels every frame; warm-up
    excluded) and, beside them, labelled as such, repeats of one warmed view. With leaf blending on,
    the same motion without it too (its cost)."""
    from bench import rrf as bench
    from rrf.realtime.from_config import camera_from_config
    from rrf.realtime.renderer import blend_of, render_moving_modes, render_timed

    from rrf.scene.point_lights import frame_lights

    cam = camera_from_config(cfg.camera, scene)
    # the default light; several point lights: the movable ones at their XML positions (all lit, each its colour)
    light = np.asarray([s.position for s in scene.point_lights if s.movable] if scene.point_lights else scene.defaults.light, np.float64)
    mf = int(cfg.render.motion_frames)
    log(f"[{scene.name}] stage timing at {cam.width}x{cam.height}: {mf} frames in motion after a warm-up, "
        f"{int(cfg.render.repeats)} repeats of one warmed view")
    blend = blend_of(cfg.render)  # render.blend_leaves=false times the renderer without leaf blending
    blends = (blend, 0.0) if blend > 0 and model.overlap > 0 else (blend,)
    modes = render_moving_modes(scene, model, mf, cam.width, cam.height, blends)
    moving = modes[0][1]
    frame, stats_view = render_timed(scene, model, cam, *frame_lights(scene, light), repeats=int(cfg.render.repeats), blend=blend)
    cost = bench.blend_cost(modes[0][0], modes[1][0], blend, float(cfg.bench.target_blend_cost)) if len(modes) > 1 else None
    record = {"ms": moving, "ms_warmed_view": stats_view, "width": cam.width, "height": cam.height,
              "model_bytes": int(model.model_bytes), "num_partitions": int(model.num_leaves),
              "motion_frames": mf, "repeats": int(cfg.render.repeats),
              "how": "ms: frames of a moving camera, light and object (renderer.render_moving), warm-up "
                     "excluded; ms_warmed_view: repeats of one view after a warm-up render of it"}
    return StageTiming(cam, light, frame, moving, stats_view, cost, record)


def evaluation_rates(b, model, timing: StageTiming, log, name: str, scene=None) -> dict:
    """The ``rates`` record: GFLOP/s of the RRF stage (grouped, gather), a dense MLP of the same
    shapes and jnp.dot, measured next to each other, and their ratios (also per CPU second, less
    sensitive to other jobs on the machine). ``scene``: the G-buffer of a scene with declared movable
    objects enters in the model's frame with its pose columns (as the renderer builds it)."""
    from bench import rrf as bench
    from rrf.scene import poses as posing
    from rrf.scene.point_lights import frame_lights

    log(f"[{name}] FLOP rates")
    g = timing.frame.gbuffer
    if scene is not None and posing.movable(scene):
        g = posing.model_inputs(scene, g, posing.pose_columns(scene, [n for n, _ in model.attributes]))
    inputs = bench.frame_inputs(model, g, frame_lights(scene, timing.light)[0] if scene is not None else timing.light[None])
    stage = bench.rrf_stage_rates(model, inputs, int(b.rate_repeats), int(b.gather_repeats))
    dense = bench.dense_mlp_rate(model, inputs["num_hits"], int(b.rate_repeats), len(inputs["lights"]))
    mm = bench.matmul_rate(int(b.matmul_size), int(b.rate_repeats))
    g, peak = stage["grouped"]["gflops"]["median"], mm["gflops"]["median"]
    return {
        "stage": stage, "dense_mlp": dense, "matmul": mm,
        "render_stage_gflops": stage["flops"] / (timing.warmed["rrf"]["median"] / 1e3) / 1e9,  # the flops of that view
        "grouped_over_matmul": g / peak, "grouped_over_dense_mlp": g / dense["gflops"]["median"],
        "dense_mlp_over_matmul": dense["gflops"]["median"] / peak,
        "gather_over_matmul": stage["gather"]["gflops"]["median"] / peak,
        "cpu_time_ratios": {
            "grouped_over_matmul": stage["grouped"]["gflops"]["per_cpu_s"] / mm["gflops"]["per_cpu_s"],
            "grouped_over_dense_mlp": stage["grouped"]["gflops"]["per_cpu_s"] / dense["gflops"]["per_cpu_s"],
            "dense_mlp_over_matmul": dense["gflops"]["per_cpu_s"] / mm["gflops"]["per_cpu_s"],
            "gather_over_matmul": stage["gather"]["gflops"]["per_cpu_s"] / mm["gflops"]["per_cpu_s"],
        },
    }


def lit_surface_mask(hit: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """False at the surface pixels the high-spp reference leaves (nearly) black, below 1e-3 of the
    median surface pixel (rays through a wall seam that hit a wall's outside, a band of a mesh whose
    smoothed normals lean away from the camera): unlit for the path tracer, while the RRF
    interpolates its neighbours. A second error measure leaves them out, for the RRF and the ladder."""
    lum = ref.sum(-1)
    return ~(hit & (lum < 1e-3 * (float(np.median(lum[hit])) if hit.any() else 0.0)))


#: The equal-error fit is trusted up to this factor past the ladder's top rung (relMSE ~ 1/spp beyond it).
MAX_EXTRAPOLATION = 4.0


def extended_ladder(spps: list[int], reference_spp: int) -> list[int]:
    """``bench.spp_ladder`` below the reference's spp, then doubled past its top while the reference
    keeps at least 4x the rung's spp: the ladder (which stops once below the RRF's error) can run until
    it brackets the error instead of extrapolating to it."""
    out = [s for s in spps if s < reference_spp] or [1]
    while 2 * out[-1] * 4 <= reference_spp:
        out.append(2 * out[-1])
    return out


def _bounded(fit: dict, ladder: list[dict], error: float, key: str) -> dict:
    """``fit`` with whether the ladder brackets ``error`` and how far past its top rung the fit
    reaches; beyond MAX_EXTRAPOLATION its spp and seconds are not trusted (``trusted`` False)."""
    top = max(r["spp"] for r in ladder)
    factor = float(fit["spp"]) / top if np.isfinite(fit["spp"]) else float("inf")
    return {**fit, "bracketed": bool(min(r[key] for r in ladder) <= error), "ladder_top_spp": int(top),
            "extrapolation_factor": factor, "trusted": bool(factor <= MAX_EXTRAPOLATION)}


def equal_quality(cfg, scene, timing: StageTiming, log) -> dict:
    """The ``equal_quality`` record: the RRF frame against Mitsuba's path tracer at the same scene,
    size and view (high-spp reference with its own seed; every ``bench.eq_stride``-th pixel): the
    spp and seconds at which path tracing reaches the RRF's error, and the speed-ups."""
    from bench import rrf as bench
    from report.ladder import equal_error_fit, time_at_error
    from rrf.scene import path_tracing
    from rrf.scene.point_lights import lit_for_mitsuba

    b, name = cfg.bench, scene.name
    cam, light, frame, stats = timing.camera, timing.light, timing.frame, timing.moving
    ref_spp = int(cfg.spp)
    log(f"[{name}] equal quality: reference at {ref_spp} spp, ladder {list(b.spp_ladder)}")
    st = int(b.eq_stride)
    with lit_for_mitsuba(scene, light):  # several point lights: every one on, where the RRF frame has them
        ref, ref_s = path_tracing.high_spp_reference(scene, cam, ref_spp, _seed(cfg.seed, 4, len(name)),
                                                     light=None if scene.point_lights else light, stride=st)
        rrf_img = frame.rgb[::st, ::st]
        rrf_err = float(bench.metrics.relmse(rrf_img, ref))
        keep = lit_surface_mask(frame.gbuffer.hit[::st, ::st], ref)
        rrf_kept = float(bench.metrics.relmse(rrf_img[keep], ref[keep]))
        ladder_spps = extended_ladder([int(s) for s in b.spp_ladder], ref_spp)
        ladder = path_tracing.path_tracing_ladder(scene, cam, ref, ladder_spps, int(b.pt_repeats), _seed(cfg.seed, 5, len(name)),
                                                  stop_below=min(rrf_err, rrf_kept), min_spp=int(b.pt_min_spp), stride=st, keep=keep)
    fit = _bounded(equal_error_fit(ladder, rrf_err, ref_spp), ladder, rrf_err, "relmse")
    fit_kept = _bounded(equal_error_fit(ladder, rrf_kept, ref_spp, key="relmse_kept"), ladder, rrf_kept, "relmse_kept")
    interp = time_at_error(ladder, rrf_err)
    pm = bench.metrics.relmse_map(rrf_img, ref).ravel()
    top = max(1, int(0.001 * pm.size))
    rrf_s = stats["total"]["median"] / 1e3
    return {
        "width": cam.width, "height": cam.height, "reference_spp": ref_spp, "reference_seconds": ref_s,
        "error_pixels": f"[::{st}, ::{st}] of the frame ({ref.shape[1]}x{ref.shape[0]})",
        "rrf_relmse": rrf_err, "rrf_psnr": float(bench.metrics.psnr(rrf_img, ref)),
        "rrf_total_ms": stats["total"], "ladder": ladder, "fit": fit, "pt_at_rrf_error_interpolated": interp,
        "speedup": fit["seconds"] / rrf_s, "speedup_interpolated": interp["seconds"] / rrf_s,
        "rrf_error_share_top_0.1pct_pixels": float(np.sort(pm)[-top:].sum() / max(pm.sum(), 1e-30)),
        "unlit_surface_pixels": int((~keep).sum()), "rrf_relmse_kept": rrf_kept, "fit_kept": fit_kept,
        "unlit_surface_pixels_black_in_rrf": int((~keep & (rrf_img.max(-1) <= 0)).sum()),
        "speedup_kept": fit_kept["seconds"] / rrf_s,
    }


def bench_scene(cfg, entry: dict | str, log, out_dir: Path | None = None) -> dict:
    """Every measurement of one scene entry (``scene_entries``), as its results.json record: the
    models, test-split errors, the user-like split and seams, stage timing, rates, equal quality."""
    entry = {"name": entry} if isinstance(entry, str) else entry
    entry = with_lights(with_portals(with_movable(entry, cfg.scene.get("movable"), cfg.bench.get("xml_movable")),
                                     cfg.scene.get("portals")), cfg.scene)
    from rrf.realtime.renderer import set_direct_spp

    scene = entry_scene(entry)
    set_direct_spp(scene, cfg.render)
    models = scene_models(cfg, entry, scene, log)
    model, main_cfg = models.model, models.main_cfg
    out = {"training": models.training, "model_dirs": models.model_dirs,
           "scene_config": {k: v for k, v in entry.items() if v is not None}, "main_budget": models.main_budget,
           "num_partitions": int(model.num_leaves), "model_bytes": int(model.model_bytes), "name": scene.name}
    out["errors"] = test_split_errors(cfg, main_cfg, scene, model, log)
    out["coverage"] = out["training"][out["main_budget"]].get("coverage")
    if cfg.bench.user_split.enabled:
        out["user_split"], out["seams"] = user_split_and_seams(cfg, main_cfg, scene, model, log, out_dir)
    timing = stage_timing(cfg, scene, model, log)
    if timing.blend_cost is not None:
        out["blend_cost"] = timing.blend_cost
    out["stages"] = timing.record
    out["rates"] = evaluation_rates(cfg.bench, model, timing, log, scene.name, scene)
    out["equal_quality"] = equal_quality(cfg, scene, timing, log)
    return out


def user_split(scene, model, main_cfg, u, seed: int, log, name: str, out_dir: Path | None) -> dict:
    """bench.user_split on one scene: the configurations (training_data.user_views: the run's seed,
    their own stream, the run's fov range), their errors (bench.rrf.user_split_errors) and the
    error-map contact sheet of the worst ``u.worst_shown`` (bench.rrf_report.user_split_sheet)."""
    from bench import rrf as bench
    from bench import rrf_report
    from bench.user_poses import draw_lights, draw_poses, pose_record
    from rrf.scene.poses import movable
    from rrf.scene.training_data import coverage, user_views

    views = user_views(scene, int(u.configs), int(u.width), int(u.height), int(main_cfg.seed),
                       main_cfg.scene.get("fov_range"))
    log(f"[{name}] user-like split: {len(views)} configurations at {u.width}x{u.height}, path tracing at "
        f"{u.pt_spp} spp, reference at {u.reference_spp} spp" + (f" (kept in {u.cache_dir})" if u.cache_dir else ""))
    t0 = time.perf_counter()
    poses = draw_poses(scene, len(views), seed) if movable(scene) else None
    lights = draw_lights(scene, len(views), seed)  # several point lights: each movable one in its own box
    if poses:
        log(f"[{name}] each configuration also places {', '.join(movable(scene))} inside its declared range")
    frames = bench.user_split_frames(scene, views, int(u.pt_spp), int(u.reference_spp), (seed, seed + 7919),
                                     cache_dir=u.cache_dir or None, poses=poses, lights=lights)
    rec, images = bench.user_split_errors(scene, model, views, frames, poses, lights)
    if scene.fixed_lights and any(not lt.delta for lt in scene.lights):
        rec["direct_noise"] = bench.direct_noise(scene, views, frames, [int(s) for s in u.direct_spps], poses,
                                                [int(s) for s in u.get("penumbra_spps", [])])
    if poses:
        rec["poses"] = [pose_record(p) for p in poses]
        rec["movable"] = {oid: {"translation": r.translation.tolist(), "angle": r.angle.tolist()}
                          for oid, r in movable(scene).items()}
    if lights:
        from rrf.scene.point_lights import movable_boxes

        rec["point_lights"] = {"boxes": {n: b.tolist() for n, b in movable_boxes(scene).items()},
                               "fixed": [s.name for s in scene.point_lights if not s.movable]}
    rec["coverage"] = coverage(views)
    rec["width"], rec["height"], rec["seconds"] = int(u.width), int(u.height), time.perf_counter() - t0
    if out_dir is not None and int(u.worst_shown) > 0:
        rec["sheet"] = rrf_report.user_split_sheet(rec, images, out_dir / f"user_split_{name}.png", int(u.worst_shown))
    return rec


def optimizer_race(cfg, main_cfgs: dict, log) -> dict:

    from bench import rrf as bench
    from rrf.scene.training_data import generate_split, spec_from_config
    from rrf.realtime.training import choose_attributes, design_matrix
    from rrf.scene.load import load_scene

    o = cfg.bench.optim
    c = main_cfgs.get(o.scene) or budget_config(cfg, o.scene, list(cfg.bench.budgets)[-1])
    scene = load_scene(o.scene)
    spec = spec_from_config(c.data, int(c.seed), c.scene.get("fov_range"))
    tr = generate_split(scene, spec, "train", c.data.cache_dir, progress=False)
    va = generate_split(scene, spec, "val", c.data.cache_dir, progress=False)
    att = choose_attributes(scene, tr, c.model.attributes, bool(c.model.to_light))
    X, Xv = design_matrix(tr, att), design_matrix(va, att)
    prob = bench.leaf_problem(X, tr.target, att, int(o.depth), int(o.max_samples_per_leaf), list(o.hidden),
                              seed=int(cfg.seed))
    L = prob["tree"].num_leaves
    log(f"optimizer race: {L} leaves, {prob['samples']} samples, Adam {o.adam_steps} steps, LM {o.lm_iterations} iterations")
    res = {"problem": {"scene": o.scene, "leaves": L, "samples": prob["samples"],
                       "max_samples_per_leaf": int(o.max_samples_per_leaf), "hidden": list(o.hidden),
                       "num_params_per_leaf": int(bench.mlp.num_params(X.shape[1], tuple(o.hidden))),
                       "val_samples": int(len(Xv))}}
    curves = {
        "adam": bench.optimizer_curve(prob, Xv, va.target, "adam", int(o.adam_steps), int(o.adam_chunk),
                                      float(o.learning_rate), seed=int(cfg.seed)),
        "lm": bench.optimizer_curve(prob, Xv, va.target, "lm", int(o.lm_iterations), int(o.lm_chunk)),
    }
    target = min(r["val_relmse"] for r in curves["adam"][1:])
    res["target_val_relmse"] = float(target)
    for k, cv in curves.items():
        res[k] = {"curve": cv, "iterations": cv[-1]["iterations"], "seconds": cv[-1]["seconds"],
                  "seconds_per_iteration": cv[-1]["seconds"] / max(cv[-1]["iterations"], 1),
                  "final_val_relmse": cv[-1]["val_relmse"], "best_val_relmse": min(r["val_relmse"] for r in cv),
                  "time_to_target": bench.time_to_error(cv, target)}
    la, ll = res["adam"]["time_to_target"], res["lm"]["time_to_target"]
    if ll is None:
        res["summary"] = (f"LM did not reach Adam's best validation relMSE {target:.4g} within {res['lm']['iterations']} "
                          f"iterations ({res['lm']['seconds']:.1f} s; best {res['lm']['best_val_relmse']:.4g}); Adam "
                          f"reached it in {la:.1f} s.")
    else:
        res["summary"] = (f"Time to validation relMSE {target:.4g}: Adam {la:.2f} s, LM {ll:.2f} s "
                          f"(LM / Adam = {ll / max(la, 1e-9):.2f}).")
    lm_best = res["lm"]["best_val_relmse"]
    res["adam_time_to_lm_best"] = bench.time_to_error(curves["adam"], lm_best)
    return res


def extra_models(paths) -> list:
    """Size and error records of more trained run directories (their metrics.json), for the size-vs-error plot."""

    out = []
    for p in paths:
        m = json.loads((Path(p) / "metrics.json").read_text())
        out.append({"dir": str(p), "label": Path(p).name, "scene": m["scene"], "model_bytes": m["model_bytes"],
                    "test_relmse_indirect": m["test_relmse_indirect"], "val_relmse_indirect": m["val_relmse_indirect"],
                    "train_s": m["train_s"], "datagen_s": m["datagen_s"], "num_partitions": m["num_partitions"],
                    "hidden": m.get("hidden"), "spp": m.get("spp"), "views": m.get("views")})
    return out


def run_bench(cfg, run_dir: str) -> dict:
    """Every measurement ``cfg.bench`` asks for; writes results.json, report.md and plots into ``run_dir``."""
    from omegaconf import OmegaConf

    from bench import rrf_report as bench_report
    from rrf.realtime.from_config import init_backend

    backend = init_backend(cfg).variant
    record = {"config": resolved_config(cfg), "versions": package_versions()}
    t_start = time.perf_counter()
    b = cfg.bench
    if not list(b.scenes) and not list(b.get("xml_scenes") or []):
        raise ValueError("bench.scenes and bench.xml_scenes are empty")
    if not list(b.budgets):
        raise ValueError("bench.budgets is empty")
    entries = scene_entries(b)
    out = Path(run_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "config.yaml", lambda tmp: OmegaConf.save(cfg, tmp, resolve=True))

    def log(msg):
        print(f"[bench {time.perf_counter() - t_start:7.1f} s] {msg}", flush=True)

    res = {"backend": backend, "versions": record["versions"], "config": record["config"],
           "machine": machine(), "scenes": {}}
    main_cfgs = {}
    for entry in entries:
        t0 = time.perf_counter()
        rec = bench_scene(cfg, entry, log, out)
        name = rec["name"]
        if name in res["scenes"]:
            raise ValueError(f"bench: two scenes are named {name!r}")
        res["scenes"][name] = rec
        rec["seconds"] = time.perf_counter() - t0
        main_cfgs[name] = budget_config(cfg, entry["name"], rec["main_budget"], entry)
        write_json_atomic(out / "results.json", res)  # partial results survive an interruption
    if b.optim.enabled:
        t0 = time.perf_counter()
        res["optimizer_race"] = optimizer_race(cfg, main_cfgs, log)
        res["optimizer_race"]["wall_seconds"] = time.perf_counter() - t0
    res["extra_models"] = extra_models(b.extra_models)
    res["target_summary"] = bench_report.target_summary(res, b)
    res["runtime_s"] = time.perf_counter() - t_start
    files = bench_report.plots(res, out)
    res["files"] = files
    report = bench_report.markdown(res, files)
    write_json_atomic(out / "results.json", res)
    write_atomic(out / "report.md", lambda tmp: Path(tmp).write_text(report))
    print(report)
    print(f"wrote {out / 'results.json'} and {out / 'report.md'}")
    return res
