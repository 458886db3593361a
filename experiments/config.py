"""Typed configuration defaults for every entry point (Hydra structured configs), in one place.

One schema per command (``TrainRrfConfig``, ``RenderRrfConfig``, ...) holding only the sections and job
keys that command reads, registered in Hydra's ConfigStore under ``<command>_schema`` and named first in
``configs/<command>.yaml``'s defaults. YAML files under ``configs/`` only select groups and state small
deltas. Every config node is a closed struct, so a key the command does not read (``train_rrf n=5``,
``train_rrf animate.n=0``) is rejected by OmegaConf; option strings are ``enum.StrEnum`` fields, which
OmegaConf validates (their members are ``str``, so library code compares and formats them as plain
strings; ``report.provenance.resolved_config`` records them as plain strings).

Every key carries its one-line description (``key(default, "help")``, a section its class docstring's
first line; ``experiments.schema_keys``): ``python -m experiments.COMMAND --help`` prints them
(``experiments.command_help``).

Nested lists (boxes, several lights, movable ranges) are typed ``List[List[Any]]``: OmegaConf rejects an
integer such as ``0`` inside a ``List[List[float]]``, so ``scene.light_box=[[0,0,0],[1,1,1]]`` would fail.
Their consumers convert and validate them (``rrf.scene.validation.validate_box``, ``np.asarray(..., float64)``).
"""
from __future__ import annotations

import dataclasses
import enum
import typing
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

from hydra.core.config_store import ConfigStore

from experiments.schema_keys import field_help, first_clause, key, section
from reproject.checks import Fallback, SearchFields, config_key


class Variant(enum.StrEnum):
    """Mitsuba variant; auto: llvm_ad_rgb where a usable libLLVM is found, else scalar_rgb."""

    auto = "auto"
    llvm_ad_rgb = "llvm_ad_rgb"
    scalar_rgb = "scalar_rgb"


class Optimizer(enum.StrEnum):
    """Leaf network fitting: Adam (full batch) or Levenberg-Marquardt (the paper's)."""

    adam = "adam"
    lm = "lm"


@dataclass
class BackendConfig:
    """Mitsuba variant and threads, JAX devices of the leaf training."""

    variant: Variant = key(Variant.auto, "Mitsuba variant; auto: llvm_ad_rgb where a usable libLLVM is found")
    threads: int = key(0, "Dr.Jit worker threads; 0 = all cores")
    # Not part of the model cache key: the sharded fit trains the same model (rrf.model.sharding).
    devices: int = key(0, "JAX devices the leaf training is sharded over: 0 = one, unsharded; n = the first n; -1 = all")


@dataclass
class MovableConfig:
    """One movable object and the range of its pose (rrf.scene.poses converts and checks it)."""

    object: str = key("???", "the object's id in the scene")
    # List[List[Any]] like the boxes (module docstring)
    translation: List[List[Any]] = key([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
                                       "[[x0,y0,z0],[x1,y1,z1]]: min/max corner of its offset, world units")
    angle: List[float] = key([0.0, 0.0], "[a0, a1]: degrees about its vertical axis through its rest pivot")


@dataclass
class PoseConfig:
    """One movable object's pose."""

    object: str = key("???", "the object's id in the scene")
    translation: List[float] = key([0.0, 0.0, 0.0], "offset from its rest position, world units")
    angle: float = key(0.0, "degrees about its vertical axis through its rest pivot")


@dataclass
class SceneConfig:
    """The scene: a built-in one or a Mitsuba XML file, its boxes and movable objects."""

    name: str = key("cornell_box", "a built-in scene (cornell_box, cornell_glossy, textured_room), or xml")
    path: Optional[str] = key(None, "Mitsuba 3 XML file for name=xml")
    light_box: Optional[List[List[Any]]] = key(None, "[[x0,y0,z0],[x1,y1,z1]] of the trained lights; null: the scene's")
    camera_box: Optional[List[List[Any]]] = key(None, "box of the trained camera origins; null: the scene's")
    target_box: Optional[List[List[Any]]] = key(None, "box of the trained camera targets; null: the scene's")
    # Only a scene that declares movable objects gets pose attributes.
    movable: List[MovableConfig] = key([], "movable objects: [{object: ID, translation: [[..],[..]], angle: [a0,a1]}, ..]")
    movable_builtin: bool = key(False, "also declare the built-in scene's own movable object (the main job sets it)")
    # Used with data.layout=independent and by bench_rrf's user-like split (rrf.scene.training_data).
    fov_range: Optional[List[float]] = key(None, "horizontal fov range (degrees) of the training views; null: scene fov -+ 20 %")


@dataclass
class CameraConfig:
    """The camera of the rendered frames; unset keys take the scene's default camera."""

    origin: Optional[List[float]] = key(None, "[x,y,z]; null: the scene's default camera")
    target: Optional[List[float]] = key(None, "[x,y,z] looked at; null: the scene's default")
    up: List[float] = key([0.0, 1.0, 0.0], "up vector")
    fov: Optional[float] = key(None, "horizontal field of view, degrees; null: the scene's")
    width: int = key(256, "frame width, pixels")
    height: int = key(256, "frame height, pixels")


class ViewLayout(enum.StrEnum):
    """Training views: each its own light, camera and fov, or the lights x cameras grid."""

    independent = "independent"
    grid = "grid"


@dataclass
class DataConfig:
    """Training data: lights x cameras views of width x height pixel-centre samples (cached)."""

    layout: ViewLayout = key(ViewLayout.independent, "independent: every view its own light, camera and fov; grid: lights x cameras")
    train_lights: int = key(24, "lights of the training views")
    train_cameras: int = key(6, "cameras of the training views")
    val_lights: int = key(4, "lights of the validation views")
    val_cameras: int = key(2, "cameras of the validation views")
    test_lights: int = key(4, "lights of the test views")
    test_cameras: int = key(2, "cameras of the test views")
    width: int = key(48, "samples per view, horizontally")
    height: int = key(48, "samples per view, vertically")
    # The targets' Monte Carlo noise is most of the measured test error at lower counts (docs/results).
    spp: int = key(512, "path-tracer samples per training target")
    views_per_shard: int = key(8, "views per cached shard file (does not change the data)")
    cache_dir: str = key(".cache/datasets", "where the data shards are kept between runs")


@dataclass
class ModelConfig:
    """The networks: layer sizes and input attributes."""

    hidden: List[int] = key([20, 10], "hidden layer widths of every leaf's network")
    grow: List[List[int]] = key([], "larger sizes tried in turn until the error target is met (empty: only hidden)")
    attributes: Optional[List[str]] = key(None, "input attributes; null: chosen from the scene's data")
    to_light: bool = key(True, "add the derived to_light (direction, log distance to the light) wherever the light is an input")


@dataclass
class PartitionConfig:
    """The kd-tree: when a leaf splits."""

    error_threshold: float = key(0.05, "leaf validation relative error below which it stops splitting")
    # The noise floor is estimated from a second independent trace of the validation targets (rrf.model.ensemble);
    # larger factors stop earlier, with fewer leaves and a larger test error (docs/results).
    noise_factor: float = key(1.1, "also stop a leaf within this factor of its Monte Carlo noise floor; 0: off")
    min_samples: int = key(256, "fewest training samples a leaf needs to split")
    # Left null, the error and the noise end the fit; the caps are safety limits derived from the data and
    # the machine (rrf.model.ensemble.leaf_cap) and stated in metrics.json fit_report.limits.
    max_depth: Optional[int] = key(None, "deepest kd-tree level; null: a safety bound no budgeted tree reaches")
    max_leaves: Optional[int] = key(None, "most leaves; null: what half the available memory holds")
    time_budget_s: Optional[float] = key(3600.0, "no partition round starts that the measured time per leaf projects past this many fit seconds; null: no limit")
    overlap: float = key(0.1, "a leaf's training box grows by this fraction of its extent per side")


@dataclass
class TrainConfig:
    """The fit of the leaf networks."""

    # Adam by default: a Levenberg-Marquardt iteration forms and solves J^T J of every leaf's network,
    # far dearer than a full-batch Adam step on a CPU (bench_rrf's optimizer race).
    optimizer: Optimizer = key(Optimizer.adam, "adam (full batch) or lm (Levenberg-Marquardt, the paper's)")
    iterations: int = key(1500, "Adam steps per partition round, or LM iterations")
    learning_rate: float = key(1e-2, "Adam's learning rate")
    max_samples_per_leaf: int = key(4096, "training samples drawn per leaf")
    # The weight of a sample is 1 / (s^2 + (relative_floor * mean s)^2), s its start network's luminance
    # there (rrf.model.ensemble.FitConfig).
    relative_floor: float = key(0.3, "relative loss of a warm-started leaf, floored at this fraction of the mean; 0: plain MSE")
    # The dim channels of a saturated colour set its hue, which FLIP sees (FitConfig.relative_channels).
    relative_channels: bool = key(True, "weigh each output channel by its own start prediction, not the luminance")


def _reproject_config():
    """The ``reproject`` section, built from reproject.checks.SearchFields (the one definition of the
    search parameters: keys, types, defaults, descriptions) plus ``fallback``."""
    hints = typing.get_type_hints(SearchFields)
    doc = SearchFields.__doc__ or ""
    fields = [(config_key(f), hints[f.name], field(default=f.default, metadata={"help": field_help(doc, f.name)}))
              for f in dataclasses.fields(SearchFields)]
    fields.append(("fallback", Fallback, key(Fallback.residual, first_clause(Fallback.__doc__ or ""))))
    cls = dataclasses.make_dataclass("ReprojectConfig", fields)
    cls.__module__ = __name__
    cls.__doc__ = "Bidirectional scene reprojection: the search, visibility and blend of the B-frames."
    return cls


ReprojectConfig = _reproject_config()


@dataclass
class RenderConfig:
    """The RRF renderer: timing repeats and leaf blending."""

    repeats: int = key(5, "timed renders after one warm-up; stage times are medians")
    motion_frames: int = key(12, "benchmarks: frames of a moving camera, light and object timed after one warm-up")
    blend_leaves: bool = key(True, "blend neighbouring kd-tree leaves near their boundaries (no seams)")
    blend_width: float = key(1.0, "blend ramps as a fraction of the training overlap, in (0, 1]")


@dataclass
class AnimateSection:
    """The animated sequence of the main job: frames, motion, references, output."""

    frames: int = key(48, "frames shown (I- and B-frames)")
    fps: int = key(24, "frame rate of the video")
    n: int = key(4, "an I-frame every n frames, n - 1 B-frames between")
    reference_every: int = key(8, "a path-traced reference for every k-th frame")
    reference_spp: int = key(256, "samples per pixel of those references")
    camera_sweep: float = key(0.35, "world units the camera moves sideways over the sequence")
    light_sweep: float = key(0.3, "world units the light moves over the sequence")
    # The main job declares the scene's movable object (configs/animate.yaml: scene.movable_builtin), so
    # the motion must stay inside the declared range (built-in: slides up to 0.32).
    object_sweep: float = key(0.3, "the box's slide, world units (it turns 120 deg per unit)")
    # The fast mode re-renders only unconverged pixels; its silhouettes rule is fast_silhouettes.
    compare_fast: bool = key(True, "with a rejection rule on, also time and score the B-frames with the rules off")
    fast_silhouettes: str = key("mix", "the fast mode's reproject.silhouettes rule: nearer or mix")
    out_dir: str = key("runs/animate", "where the report, video, frames and metrics.json go")


def _seed():
    return key(0, "random seed of the views, traces and fit")


def _recorded_seed(what: str):
    return key(0, f"recorded with the run (the {what} draws no random numbers)")


def _progress():
    return key(True, "progress bars on a terminal, plain lines otherwise; false: neither")


def _png():
    return key(True, "write a tone-mapped PNG beside every EXR")


def _light():
    return key(None, "point light position [x,y,z]; null: the scene's default")


def _out():
    return key(None, "output frame file (.exr)", required=True)


def _resume(what: str):
    return key(True, f"continue an interrupted fit from {what}")


# Job keys (docs/design.md command lines), each in the schemas of the commands that read it.


@dataclass
class TrainRrfConfig:
    scene: SceneConfig = section(SceneConfig)
    backend: BackendConfig = section(BackendConfig)
    data: DataConfig = section(DataConfig)
    model: ModelConfig = section(ModelConfig)
    partition: PartitionConfig = section(PartitionConfig)
    train: TrainConfig = section(TrainConfig)
    seed: int = _seed()
    progress: bool = _progress()
    resume: bool = _resume("the run directory's state")


@dataclass
class NeighbourCameraConfig:
    """The camera of a next or previous frame (render_rrf's flow channels); the frame size is this frame's."""

    origin: Optional[List[float]] = key(None, "null: this frame's camera origin")
    target: Optional[List[float]] = key(None, "null: this frame's camera target")
    up: Optional[List[float]] = key(None, "null: this frame's camera up")
    fov: Optional[float] = key(None, "horizontal, degrees; null: this frame's fov")


@dataclass
class RenderRrfConfig:
    """No scene section: the scene is the one the run was trained on (its stored scene config)."""

    camera: CameraConfig = section(CameraConfig)
    backend: BackendConfig = section(BackendConfig)
    render: RenderConfig = section(RenderConfig)
    seed: int = _recorded_seed("renderer")
    progress: bool = _progress()
    png: bool = _png()
    run_dir: Optional[str] = key(None, "trained run directory (train_rrf's)", required=True)
    light: Optional[List[float]] = _light()
    lights: Optional[List[List[Any]]] = key(None, "several point lights [[x,y,z],..], summed by linearity")
    light_colors: Optional[List[List[Any]]] = key(None, "their RGB colours relative to the trained light")
    # Unlisted objects stay at rest.
    pose: List[PoseConfig] = key([], "poses of the run's movable objects [{object: ID, translation: [x,y,z], angle: DEG}, ..]; "
                                     "outside the declared range: an error")
    out: Optional[str] = _out()
    next_camera: NeighbourCameraConfig = section(NeighbourCameraConfig)
    next_light: Optional[List[float]] = key(None, "next frame's light: writes fwd.* (a light's move carries no surface point)")
    next_pose: List[PoseConfig] = key([], "next frame's poses: writes fwd.*; unlisted objects keep this frame's")
    prev_camera: NeighbourCameraConfig = section(NeighbourCameraConfig)
    prev_light: Optional[List[float]] = key(None, "previous frame's light: writes bwd.*")
    prev_pose: List[PoseConfig] = key([], "previous frame's poses: writes bwd.*; unlisted objects keep this frame's")


@dataclass
class ReferenceConfig:
    scene: SceneConfig = section(SceneConfig)
    camera: CameraConfig = section(CameraConfig)
    backend: BackendConfig = section(BackendConfig)
    seed: int = _seed()
    progress: bool = _progress()
    png: bool = _png()
    light: Optional[List[float]] = _light()
    spp: int = key(256, "samples per pixel")
    out: Optional[str] = _out()


@dataclass
class InterpolateConfig:
    reproject: ReprojectConfig = section(ReprojectConfig)
    seed: int = _recorded_seed("search")
    progress: bool = _progress()
    png: bool = _png()
    prev: Optional[str] = key(None, "I-frame at t with R,G,B,Z,fwd.*", required=True)
    next: Optional[str] = key(None, "I-frame at t+1 with R,G,B,Z,bwd.*", required=True)
    n: int = key(2, "B-frames at alpha = k/n, k = 1..n-1")
    out_dir: Optional[str] = key(None, "directory for b_K.exr and interpolate.json", required=True)


@dataclass
class AnimateConfig:
    scene: SceneConfig = section(SceneConfig)
    camera: CameraConfig = section(CameraConfig)
    backend: BackendConfig = section(BackendConfig)
    data: DataConfig = section(DataConfig)
    model: ModelConfig = section(ModelConfig)
    partition: PartitionConfig = section(PartitionConfig)
    train: TrainConfig = section(TrainConfig)
    render: RenderConfig = section(RenderConfig)
    reproject: ReprojectConfig = section(ReprojectConfig)
    animate: AnimateSection = section(AnimateSection)
    seed: int = _seed()
    progress: bool = _progress()
    run_dir: Optional[str] = key(None, "trained run directory; null: the model cache (trained on demand)")
    resume: bool = _resume("the cache's state (a model trained on demand)")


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


@dataclass
class RrfBenchSection:
    """bench_rrf's scenes, budgets, targets and measurement sizes."""

    scenes: List[str] = key(["cornell_box", "cornell_glossy", "textured_room"], "built-in scenes benchmarked")
    xml_scenes: List[str] = key([], "Mitsuba XML scenes benchmarked after scenes, each with FILE.boxes.json beside it")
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
class BenchRrfConfig:
    scene: SceneConfig = section(SceneConfig)
    camera: CameraConfig = section(CameraConfig)
    backend: BackendConfig = section(BackendConfig)
    data: DataConfig = section(DataConfig)
    model: ModelConfig = section(ModelConfig)
    partition: PartitionConfig = section(PartitionConfig)
    train: TrainConfig = section(TrainConfig)
    render: RenderConfig = section(RenderConfig)
    seed: int = _seed()
    progress: bool = _progress()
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
    # G-buffer and flows stay at pixel centres; same world motions as the main cases.
    aa_supersample: int = key(3, "anti-aliased variant: colour supersampled aa_supersample^2 per pixel; 0 or 1: off")
    aa_speeds: List[str] = key(["moderate"], "speeds of the anti-aliased variant")
    aa_ns: List[int] = key([4], "intervals of the anti-aliased variant")
    plots: bool = key(True, "draw the plots")


@dataclass
class BenchReprojectConfig:
    scene: SceneConfig = section(SceneConfig)
    camera: CameraConfig = section(CameraConfig)
    backend: BackendConfig = section(BackendConfig)
    data: DataConfig = section(DataConfig)
    model: ModelConfig = section(ModelConfig)
    partition: PartitionConfig = section(PartitionConfig)
    train: TrainConfig = section(TrainConfig)
    reproject: ReprojectConfig = section(ReprojectConfig)
    seed: int = _seed()
    progress: bool = _progress()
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
class CompareConfig:
    """``python -m experiments.compare A.exr REF.exr [out=FILE.png]``: no scene, model or backend sections."""

    a: Optional[str] = key(None, "frame file to score (or the first path on the command line)", required=True)
    ref: Optional[str] = key(None, "reference frame file (or the second path)", required=True)
    out: Optional[str] = key(None, "side-by-side picture FILE.png (and FILE.png.json); null: print only")


#: Command (``configs/<command>.yaml``, ``python -m experiments.<command>``) -> its schema.
SCHEMAS = {
    "train_rrf": TrainRrfConfig,
    "render_rrf": RenderRrfConfig,
    "reference": ReferenceConfig,
    "interpolate": InterpolateConfig,
    "animate": AnimateConfig,
    "bench_rrf": BenchRrfConfig,
    "bench_reproject": BenchReprojectConfig,
    "bench_scaling": BenchScalingConfig,
    "compare": CompareConfig,
}


def register() -> None:
    """Register every command's schema with Hydra's ConfigStore as ``<command>_schema`` (idempotent)."""
    for name, node in SCHEMAS.items():
        ConfigStore.instance().store(name=f"{name}_schema", node=node)


register()
