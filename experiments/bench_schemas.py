"""Schemas of the benchmark commands (bench_rrf, bench_reproject, bench_scaling, bench_scene_load): their
own sections (``bench.*``, ``scaling.*``, ``scene_load.*``) on top of the shared ones
(``experiments.schema_sections``); registered with the rest by ``experiments.config``."""
from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any, Dict, List, Optional

from experiments.schema_keys import key, section
from experiments.schema_sections import (BackendConfig, CameraConfig, RenderConfig, ReprojectConfig, SceneConfig,
                                         TrainingSections, _progress, _resume, _seed)


# --------------------------------------------------------------------------------------------------
# Benchmark commands: their own sections (bench.*, scaling.*) on top of the shared ones
# --------------------------------------------------------------------------------------------------


class Scenario(enum.StrEnum):
    """bench_reproject motion scenarios (the light stays fixed)."""

    camera = "camera"
    object = "object"
    both = "both"


class BFrameMethod(enum.StrEnum):
    """bench_reproject methods: the bidirectional search (also with ``fill=farther``) and the baselines."""

    bidirectional = "bidirectional"
    bidirectional_farther = "bidirectional_farther"
    reverse = "reverse"
    splat = "splat"
    crossfade = "crossfade"
    minterpolate = "minterpolate"


class ScalingCost(enum.StrEnum):
    """bench_scaling sweeps."""

    resolution = "resolution"
    partitions = "partitions"
    lights = "lights"
    bframes_n = "bframes_n"
    leaves = "leaves"
    triangles = "triangles"


@dataclass
class OptimizerRaceConfig:
    """bench_rrf's LM against Adam race on one small problem."""

    enabled: bool = key(True, "run the race")
    scene: str = key("cornell_box", "its main-budget dataset is used")
    depth: int = key(1, "uniform kd-tree depth: 2**depth fixed leaves")
    max_samples_per_leaf: int = key(2048, "training samples per leaf")
    hidden: List[int] = key([20, 10], "hidden layer widths")
    adam_steps: int = key(1500, "Adam steps (the training default, train.iterations)")
    adam_chunk: int = key(50, "Adam steps between two points of its curve")
    learning_rate: float = key(1e-2, "Adam's learning rate")
    lm_iterations: int = key(25, "LM iterations")
    lm_chunk: int = key(1, "LM iterations between two points of its curve")


@dataclass
class UserSplitConfig:
    """bench_rrf's user-like split: random light, camera and fov configurations inside the scene's boxes."""

    enabled: bool = key(True, "measure the split (its own seed stream)")
    configs: int = key(16, "random (light, camera, fov) configurations")
    width: int = key(128, "frame width, pixels")
    height: int = key(128, "frame height, pixels")
    pt_spp: int = key(64, "samples per pixel of the path tracer compared with the RRF")
    # High enough that the reference's own noise is a small part of the RRF's measured error.
    reference_spp: int = key(4096, "samples per pixel of the pixel-centre reference")
    # Keyed by scene, state, camera, spp, seed and Mitsuba (rrf.scene.reference_cache).
    cache_dir: str = key(".cache/references", "where its path-traced frames are kept between runs; \"\": trace every run")
    worst_shown: int = key(4, "configurations in the error-map contact sheet (the worst by RRF relMSE)")
    # Scenes with sampled lights only (area, constant, environment; rrf.scene.lights).
    direct_spps: List[int] = key([1, 2, 4, 8, 16], "render.direct_spp and environment_spp values (set together) whose direct-light noise and cost are measured here")
    penumbra_spps: List[int] = key([0, 8, 16], "render.penumbra_spp values measured beside each direct_spp (scenes with a polygonal area light)")


@dataclass
class RrfBenchSection:
    """bench_rrf's scenes, budgets, targets and measurement sizes."""

    scenes: List[str] = key(["cornell_box", "cornell_glossy", "textured_room"], "built-in scenes benchmarked")
    xml_scenes: List[str] = key([], "Mitsuba XML scenes benchmarked after scenes, each with FILE.boxes.json beside it")
    # Without an entry, an XML scene declares the command line's scene.movable (bench.rrf_run.with_movable).
    xml_movable: Dict[str, Any] = key({}, "per XML scene (its file stem): its movable objects, as scene.movable; "
                                          "the user-like split draws their poses too")
    # debug: the debug preset's data/model/partition/train sections; default: this run's own sections.
    budgets: List[str] = key(["debug", "default"], "training budgets (default or a key of budget_sections); the last is the main model")
    targets: Dict[str, float] = key({"cornell_box": 0.01, "cornell_glossy": 0.03, "textured_room": 0.03},
                                    "per scene: the test indirect relMSE target")
    test_image_size: int = key(96, "size of the full test images (capped by camera.width/height); references at data.spp")
    matmul_size: int = key(2048, "size of the jnp.dot rate the RRF's evaluation rate is set against")
    rate_repeats: int = key(15, "timed runs of each rate")
    gather_repeats: int = key(3, "timed runs of the per-point gather evaluation")
    # Beyond the ladder's top, relMSE ~ 1/spp is extrapolated (report.ladder.equal_error_fit).
    spp_ladder: List[int] = key([1, 2, 4, 8, 16, 32, 64], "path-tracing spp ladder; stops once below the RRF's error")
    pt_repeats: int = key(3, "timed runs of each rung of the ladder")
    pt_min_spp: int = key(4, "the ladder runs at least up to this spp")
    # The reference (spp, top level) then costs 1/eq_stride^2 per spp, so it can have more spp.
    eq_stride: int = key(2, "equal-quality errors on the pixels [::eq_stride, ::eq_stride] (times: the whole frame)")
    target_rate_fraction: float = key(0.3, "target: RRF GFLOP/s at least this fraction of jnp.dot's")
    target_speedup: float = key(300.0, "target: equal-quality speed-up over the path tracer")
    target_blend_cost: float = key(1.3, "target: traversal + rrf stages with leaf blending over those without")
    extra_models: List[str] = key([], "more run dirs for the size-vs-error plot")
    # configs/bench_rrf.yaml composes debug: the debug preset's data, model, partition, train.
    budget_sections: Dict[str, Any] = key({}, "training sections of the named budgets, as Hydra composes them")
    optim: OptimizerRaceConfig = section(OptimizerRaceConfig)
    user_split: UserSplitConfig = section(UserSplitConfig)


@dataclass
class BenchRrfConfig(TrainingSections):
    camera: CameraConfig = section(CameraConfig)
    render: RenderConfig = section(RenderConfig)
    spp: int = key(4096, "equal-quality reference spp (independent seed) on every bench.eq_stride-th pixel")
    resume: bool = _resume("the cache's state (models trained on demand)")
    bench: RrfBenchSection = section(RrfBenchSection)


# Off the exactly symmetric default Cornell camera (world units): there the rays along the image
# diagonals hit the seams where two wall rectangles meet and miss both ("crack" pixels that come back as
# background inside the box), which no reprojection can predict. Slightly off that pose there are none.
CAMERA_OFFSET = (0.013, 0.007, 0.0)


@dataclass
class ReprojectBenchSection:
    """bench_reproject's scenarios, speeds, methods and its ablation, glossy and timing cases."""

    out_dir: str = key("runs/bench_reproject/${now:%Y-%m-%d_%H-%M-%S}", "the run directory")
    scenarios: List[Scenario] = key(list(Scenario), "motion scenarios")
    speeds: Dict[str, float] = key({"slow": 3.0, "moderate": 10.0, "fast": 30.0},
                                   "target max screen displacement between I-frames, px at speed_reference_width")
    speed_reference_width: int = key(256, "frame width the speeds are given at (scaled with camera.width)")
    camera_offset: List[float] = key(list(CAMERA_OFFSET), "camera offset off the symmetric pose (its crack pixels)")
    run_speeds: List[str] = key(["slow", "moderate", "fast"], "keys of speeds to run")
    ns: List[int] = key([2, 4, 8], "I-frame intervals n")
    methods: List[BFrameMethod] = key(list(BFrameMethod), "the bidirectional search and the baselines")
    ffmpeg: bool = key(True, "minterpolate (skipped anyway when no ffmpeg binary is found)")
    flip: bool = key(True, "score FLIP beside PSNR and relMSE")
    repeats: int = key(5, "timed runs per measurement after one warm-up")
    calibrate_steps: int = key(5, "secant steps scaling a motion to its target displacement")
    calibrate_tolerance: float = key(0.02, "relative tolerance of that calibration")
    ablation: bool = key(True, "run the initialisation ablation")
    ablation_scenario: Scenario = key(Scenario.both, "scenario of the ablation")
    ablation_speed: str = key("moderate", "speed of the ablation")
    ablation_ns: List[int] = key([4, 8], "intervals of the ablation")
    glossy: bool = key(True, "run the glossy-highlight case (a moving light)")
    glossy_scene: str = key("cornell_glossy", "scene of the glossy case")
    glossy_compare_scene: str = key("cornell_box", "diffuse scene under the same light motion")
    # Low and in front, sweeping sideways, so the gold box's front face shows a highlight that moves across it.
    glossy_light_start: List[float] = key([-0.4, 0.35, 0.5], "light position at the first I-frame (world)")
    glossy_light_end: List[float] = key([0.4, 0.35, 0.5], "light position at the second I-frame (world)")
    glossy_n: int = key(4, "interval of the glossy case")
    glossy_run_dir: Optional[str] = key(None, "trained model of glossy_scene; null: the model cache")
    timing: bool = key(True, "run the B-frame / I-frame / path-tracer timing")
    timing_size: int = key(512, "frame size of the timing")
    timing_scenario: Scenario = key(Scenario.both, "scenario of the timing")
    timing_speed: str = key("moderate", "its world motion, calibrated at camera.width, rendered at timing_size")
    timing_n: int = key(4, "interval of the timing")
    timing_render_repeats: int = key(5, "timed RRF I-frame renders")
    timing_reference_spp: int = key(256, "spp of the timed path-traced reference")
    timing_reference_repeats: int = key(1, "timed path-traced references")
    variants: Dict[str, Any] = key({}, "search settings {name: {reproject key: value}} scored and timed against the "
                                       "command's own on the timing case")
    variant_rounds: int = key(9, "interleaved rounds of the timing case's kernel per setting of variants")
    # G-buffer and flows stay at pixel centres; same world motions as the main cases.
    aa_supersample: int = key(3, "anti-aliased variant: colour supersampled aa_supersample^2 per pixel; 0 or 1: off")
    aa_speeds: List[str] = key(["moderate"], "speeds of the anti-aliased variant")
    aa_ns: List[int] = key([4], "intervals of the anti-aliased variant")
    plots: bool = key(True, "draw the plots")


@dataclass
class BenchReprojectConfig(TrainingSections):
    camera: CameraConfig = section(CameraConfig)
    reproject: ReprojectConfig = section(ReprojectConfig)
    resume: bool = _resume("the cache's state (models trained on demand)")
    bench: ReprojectBenchSection = section(ReprojectBenchSection)


@dataclass
class ScalingSection:
    """bench_scaling's sweeps and the synthetic models they time."""

    costs: List[ScalingCost] = key(list(ScalingCost), "the sweeps to run")
    resolutions: List[int] = key([64, 128, 256, 512], "frame sizes of the resolution sweep")
    size: int = key(256, "frame size of the partitions and lights sweeps")
    partitions: List[int] = key([1, 4, 16, 64, 256], "leaves of the partitions sweep (powers of two)")
    lights: List[int] = key([1, 2, 4, 8, 16], "light counts of the lights sweep")
    ns: List[int] = key([2, 3, 4, 6, 8], "intervals n of the B-frame sweep")
    bframe_size: int = key(256, "frame size of the B-frame sweep")
    bframe_repeats: int = key(5, "timed rounds of the B-frame sweep")
    hidden: List[int] = key([20, 10], "hidden widths of the random networks")
    leaves: int = key(64, "partitions of the model in the resolution and lights sweeps")
    attributes: List[str] = key(["position", "light", "normal", "diffuse"], "input attributes of the random networks")
    # The leaves sweep fits synthetic data (no Mitsuba) to exactly each leaf count, then renders models of those counts.
    leaf_counts: List[int] = key([64, 256, 1024, 2048, 4096], "leaf counts of the leaves sweep (powers of two)")
    leaf_samples: int = key(64, "leaves sweep: training samples per leaf of the synthetic fit")
    leaf_steps: int = key(20, "leaves sweep: Adam steps per round of the synthetic fit")
    leaf_frame_size: int = key(512, "leaves sweep: frame size of the traversal and rrf timings")
    # The triangles sweep writes a room around one sphere of each count into the run directory.
    triangle_counts: List[int] = key([1000, 10000, 100000, 1000000], "triangles sweep: the sphere's triangles (at least)")


@dataclass
class BenchScalingConfig:
    scene: SceneConfig = section(SceneConfig)
    backend: BackendConfig = section(BackendConfig)
    render: RenderConfig = section(RenderConfig)
    reproject: ReprojectConfig = section(ReprojectConfig)
    seed: int = _seed()
    progress: bool = _progress()
    scaling: ScalingSection = section(ScalingSection)


@dataclass
class StagesBenchSection:
    """bench_stages' scenes, their training budgets and the targets beside the reference scene."""

    scenes: List[str] = key(["cornell_box", "cornell_glossy", "textured_room", "plant", "kitchen"],
                            "built-in scenes timed, all in one run (interleaved rounds)")
    # Rows named by their file stems; scene.movable declares their movable objects (bench.rrf_run.with_movable).
    xml_scenes: List[str] = key([], "Mitsuba XML scenes timed after scenes, each with FILE.boxes.json beside it")
    budgets: Dict[str, str] = key({}, "per scene: its training budget (default, or a key of budget_sections); absent: default")
    # configs/bench_stages.yaml composes debug (the debug preset's sections) and defines reduced.
    budget_sections: Dict[str, Any] = key({}, "training sections of the named budgets")
    reference_scene: str = key("cornell_box", "the scene whose frame the others' frame times are divided by")
    target_ratio: float = key(3.0, "target: a scene's frame time at most this many times the reference scene's")
    target_model_mb: float = key(30.0, "target: model size, MB")


@dataclass
class BenchStagesConfig(TrainingSections):
    camera: CameraConfig = section(CameraConfig)
    render: RenderConfig = section(RenderConfig)
    resume: bool = _resume("the cache's state (models trained on demand)")
    bench: StagesBenchSection = section(StagesBenchSection)


@dataclass
class SceneLoadSection:
    """bench_scene_load's synthetic XML scenes and how often each is loaded."""

    counts: List[int] = key([100, 1000, 10000], "shape counts N of the synthetic scenes (a room with N small objects)")
    repeats: int = key(3, "timed loads per scene after one warm-up (median, min, max)")
    gbuffer_size: int = key(64, "side of the G-buffer whose every hit must map to an object, pixels")


@dataclass
class BenchSceneLoadConfig:
    backend: BackendConfig = section(BackendConfig)
    progress: bool = _progress()
    scene_load: SceneLoadSection = section(SceneLoadSection)
