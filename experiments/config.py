"""Typed configuration defaults for every entry point (Hydra structured configs), in one place.

One schema per command (``TrainRrfConfig``, ``RenderRrfConfig``, ...): the shared sections
(``Sections``) plus only the job keys that command reads, registered in Hydra's ConfigStore under
``<command>_schema`` and named first in ``configs/<command>.yaml``'s defaults. YAML files under
``configs/`` only select groups and state small deltas. Every config node is a closed struct, so an
unknown key (``train_rrf n=5``) is rejected by OmegaConf; option strings are ``enum.StrEnum`` fields,
which OmegaConf validates (their members are ``str``, so library code compares and formats them as
plain strings; ``experiments.common.resolved_config`` records them as plain strings).

Nested lists (boxes, several lights, movable ranges) are typed ``List[List[Any]]``: OmegaConf rejects an integer such
as ``0`` inside a ``List[List[float]]``, so ``scene.light_box=[[0,0,0],[1,1,1]]`` would fail. Their
consumers convert and validate them (``rrf.scene.validation.validate_box``, ``np.asarray(..., float64)``).
"""
from __future__ import annotations

import dataclasses
import enum
import typing
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

from hydra.core.config_store import ConfigStore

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
    variant: Variant = Variant.auto
    threads: int = 0  # Dr.Jit worker threads; 0 = all cores
    # JAX devices the leaf training is sharded over along the leaf axis (rrf.model.sharding): 0 = one device,
    # unsharded; n >= 1 = the first n devices; -1 = all of jax.devices(). (Not part of the model cache key.)
    devices: int = 0


@dataclass
class MovableConfig:
    object: str = "???"
    # List[List[Any]] like the boxes (module docstring); rrf.scene.poses converts and checks it
    translation: List[List[Any]] = field(default_factory=lambda: [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    angle: List[float] = field(default_factory=lambda: [0.0, 0.0])


@dataclass
class PoseConfig:
    object: str = "???"
    translation: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    angle: float = 0.0


@dataclass
class SceneConfig:
    name: str = "cornell_box"  # a built-in scene, or xml
    path: Optional[str] = None  # Mitsuba 3 XML file for name=xml
    light_box: Optional[List[List[Any]]] = None  # [[x0,y0,z0],[x1,y1,z1]]; None: the scene's default
    camera_box: Optional[List[List[Any]]] = None
    target_box: Optional[List[List[Any]]] = None
    # Movable objects (rrf.scene.poses): each {object: ID, translation: [[x0,y0,z0],[x1,y1,z1]] (min/max
    # corner of its offset, world units), angle: [a0, a1] (degrees about its vertical axis through its rest
    # pivot)}; only a scene that declares some gets pose attributes. movable_builtin: also declare the
    # built-in scene's own (SceneDefaults.movable_ranges; the main job sets it).
    movable: List[MovableConfig] = field(default_factory=list)
    movable_builtin: bool = False
    # Horizontal fov range (degrees) of the training, validation and test views (data.layout=independent)
    # and of bench_rrf's user-like split; None: the scene's camera fov -+ 20 % (rrf.scene.training_data).
    fov_range: Optional[List[float]] = None


@dataclass
class CameraConfig:
    origin: Optional[List[float]] = None  # None: the scene's default camera
    target: Optional[List[float]] = None
    up: List[float] = field(default_factory=lambda: [0.0, 1.0, 0.0])
    fov: Optional[float] = None  # horizontal, degrees
    width: int = 256
    height: int = 256


class ViewLayout(enum.StrEnum):
    """Training views: each its own light, camera and fov, or the lights x cameras grid."""

    independent = "independent"
    grid = "grid"


@dataclass
class DataConfig:
    """Training data: lights x cameras views of ``width`` x ``height`` pixel-centre samples; with
    ``layout=independent`` every one of those views has its own light, camera and fov."""

    layout: ViewLayout = ViewLayout.independent
    train_lights: int = 24
    train_cameras: int = 6
    val_lights: int = 4
    val_cameras: int = 2
    test_lights: int = 4
    test_cameras: int = 2
    width: int = 48
    height: int = 48
    # Path-tracer samples per target: the targets' Monte Carlo noise is most of the measured test error
    # at lower counts (docs/results).
    spp: int = 512
    views_per_shard: int = 8
    cache_dir: str = ".cache/datasets"


@dataclass
class ModelConfig:
    hidden: List[int] = field(default_factory=lambda: [20, 10])
    # Sizes tried smallest first until the error target is met (empty: only ``hidden``).
    grow: List[List[int]] = field(default_factory=list)
    attributes: Optional[List[str]] = None  # None: chosen from the scene's data
    # With attributes chosen from the data: wherever the light is an input, add the derived to_light
    # (direction and log distance from the point to the light; rrf.model.features).
    to_light: bool = True


@dataclass
class PartitionConfig:
    error_threshold: float = 0.05  # leaf validation relative error to stop splitting
    # Also stop splitting a leaf whose validation relative error is at most this factor times its
    # Monte Carlo noise floor (estimated from a second independent trace of the validation targets;
    # rrf.model.ensemble docstring); 0 switches the rule off. Larger factors stop earlier, with fewer
    # leaves and a larger test error (docs/results).
    noise_factor: float = 1.1
    min_samples: int = 256
    max_depth: int = 6
    max_leaves: int = 64
    overlap: float = 0.1  # expanded training box, fraction of the leaf extent per side


@dataclass
class TrainConfig:
    # Adam by default: a Levenberg-Marquardt iteration forms and solves J^T J of every leaf's network,
    # far dearer than a full-batch Adam step on a CPU (bench_rrf's optimizer race). lm is the paper's.
    optimizer: Optimizer = Optimizer.adam
    iterations: int = 1500  # Adam steps per partition round, or LM iterations
    learning_rate: float = 1e-2
    max_samples_per_leaf: int = 4096
    # Relative loss: a warm-started leaf weighs each sample by 1 / (s^2 + (relative_floor * mean s)^2), s its
    # start network's luminance there (rrf.model.ensemble.FitConfig); 0: plain MSE.
    relative_floor: float = 0.3
    # ... each output channel by its own start prediction instead of the luminance (FitConfig.relative_channels):
    # the dim channels of a saturated colour set its hue, which FLIP sees.
    relative_channels: bool = True


def _reproject_config():
    """The ``reproject`` section, built from reproject.checks.SearchFields (the one definition of the
    search parameters: keys, types, defaults) plus ``fallback``."""
    hints = typing.get_type_hints(SearchFields)
    fields = [(config_key(f), hints[f.name], field(default=f.default)) for f in dataclasses.fields(SearchFields)]
    fields.append(("fallback", Fallback, field(default=Fallback.residual)))
    cls = dataclasses.make_dataclass("ReprojectConfig", fields)
    cls.__module__, cls.__doc__ = __name__, "Bidirectional scene reprojection: " + (SearchFields.__doc__ or "")
    return cls


ReprojectConfig = _reproject_config()


@dataclass
class RenderConfig:
    repeats: int = 5  # timed renders after one warm-up; stage times are medians
    motion_frames: int = 12  # benchmarks: frames of a moving camera, light and object timed after one warm-up
    blend_leaves: bool = True  # blend neighbouring kd-tree leaves near their boundaries (no seams)
    blend_width: float = 1.0  # blend ramps as a fraction of the training overlap, in (0, 1]


@dataclass
class AnimateSection:
    frames: int = 48  # frames shown (I- and B-frames)
    fps: int = 24
    n: int = 4  # an I-frame every n frames, n - 1 B-frames between
    reference_every: int = 8  # path-traced reference for every k-th frame
    reference_spp: int = 256
    camera_sweep: float = 0.35  # world units the camera moves sideways over the sequence
    light_sweep: float = 0.3
    # The box's slide (world units; it turns 120 deg per unit). The main job declares the scene's movable
    # object (configs/animate.yaml: scene.movable_builtin), so the RRF takes its pose as input; the
    # motion must stay inside the declared range (built-in: slides up to 0.32).
    object_sweep: float = 0.3
    # With a rejection rule on (reproject.silhouettes=reject, reproject.color_tol), also run every interval's
    # B-frames with both rules off (the fast mode: only unconverged pixels re-rendered; its silhouettes
    # rule is fast_silhouettes, nearer or mix), timed and scored the same way: the report gives both
    # modes' frame rate and error from one run.
    compare_fast: bool = True
    fast_silhouettes: str = "mix"
    out_dir: str = "runs/animate"


@dataclass
class RunSections:
    """The sections every command's schema shares; each command reads the ones it needs."""

    camera: CameraConfig = field(default_factory=CameraConfig)
    backend: BackendConfig = field(default_factory=BackendConfig)
    data: DataConfig = field(default_factory=DataConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    partition: PartitionConfig = field(default_factory=PartitionConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    render: RenderConfig = field(default_factory=RenderConfig)
    reproject: ReprojectConfig = field(default_factory=ReprojectConfig)
    animate: AnimateSection = field(default_factory=AnimateSection)
    seed: int = 0


@dataclass
class Sections(RunSections):
    """RunSections and the scene: every command's but render_rrf's, whose scene is its run's."""

    scene: SceneConfig = field(default_factory=SceneConfig)


# Job keys (docs/design.md command lines), each in the schemas of the commands that read it.


@dataclass
class TrainRrfConfig(Sections):
    resume: bool = True  # continue an interrupted fit from the run directory's state


@dataclass
class NeighbourCameraConfig:
    """The camera of a next or previous frame (render_rrf's flow channels); the frame size is this frame's."""

    origin: Optional[List[float]] = None  # None: this frame's camera origin
    target: Optional[List[float]] = None  # None: this frame's camera target
    up: Optional[List[float]] = None  # None: this frame's camera up
    fov: Optional[float] = None  # horizontal, degrees; None: this frame's fov


@dataclass
class RenderRrfConfig(RunSections):
    """No scene section: the scene is the one the run was trained on (its stored scene config)."""

    run_dir: Optional[str] = None  # trained model directory
    light: Optional[List[float]] = None  # point light position; None: the scene's default
    lights: Optional[List[List[Any]]] = None  # several lights, by linearity
    light_colors: Optional[List[List[Any]]] = None  # RGB relative to the trained light
    # Poses of the run's declared movable objects: [{object: ID, translation: [x,y,z], angle: DEG}, ..]
    # (unlisted ones at rest); a pose outside the declared range is an error.
    pose: List[PoseConfig] = field(default_factory=list)
    out: Optional[str] = None  # output frame file
    next_camera: NeighbourCameraConfig = field(default_factory=NeighbourCameraConfig)  # next frame's camera: writes fwd.* (flow to it)
    next_light: Optional[List[float]] = None  # next frame's light (writes fwd.*; a light's move carries no surface point)
    next_pose: List[PoseConfig] = field(default_factory=list)  # next frame's poses (writes fwd.*); unlisted objects keep this frame's
    prev_camera: NeighbourCameraConfig = field(default_factory=NeighbourCameraConfig)  # previous frame's camera: writes bwd.*
    prev_light: Optional[List[float]] = None  # previous frame's light (writes bwd.*)
    prev_pose: List[PoseConfig] = field(default_factory=list)  # previous frame's poses (writes bwd.*); unlisted keep this frame's


@dataclass
class ReferenceConfig(Sections):
    light: Optional[List[float]] = None  # point light position; None: the scene's default
    spp: int = 256  # samples per pixel
    out: Optional[str] = None  # output frame file


@dataclass
class InterpolateConfig(Sections):
    prev: Optional[str] = None  # I-frame at t with R,G,B,Z,fwd.*
    next: Optional[str] = None  # I-frame at t+1 with R,G,B,Z,bwd.*
    n: int = 2  # B-frames at alpha = k/n, k = 1..n-1
    out_dir: Optional[str] = None  # writes b_K.exr and interpolate.json


@dataclass
class AnimateConfig(Sections):
    run_dir: Optional[str] = None  # trained model directory; None: the model cache (trained on demand)
    resume: bool = True  # of a model trained on demand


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


@dataclass
class OptimizerRaceConfig:
    """bench_rrf's LM against Adam race on one small problem."""

    enabled: bool = True
    scene: str = "cornell_box"  # its main-budget dataset is used
    depth: int = 1  # uniform kd-tree depth: 2**depth fixed leaves
    max_samples_per_leaf: int = 2048
    hidden: List[int] = field(default_factory=lambda: [20, 10])
    adam_steps: int = 1500  # the training default (train.iterations)
    adam_chunk: int = 50
    learning_rate: float = 1e-2
    lm_iterations: int = 25
    lm_chunk: int = 1


@dataclass
class UserSplitConfig:
    """bench_rrf's user-like split: random (light, camera, fov) configurations inside the scene's boxes
    (their own seed stream), RRF and a pt_spp path tracer against a reference_spp pixel-centre reference."""

    enabled: bool = True
    configs: int = 16
    width: int = 128
    height: int = 128
    pt_spp: int = 64
    # High enough that the reference's own noise is a small part of the RRF's measured error.
    reference_spp: int = 4096
    # Where the configurations' path-traced frames and references are kept between runs (keyed by
    # scene, state, camera, spp, seed and Mitsuba: rrf.scene.reference_cache); "" traces every run.
    cache_dir: str = ".cache/references"
    worst_shown: int = 4  # configurations in the error-map contact sheet (the worst by RRF relMSE)


@dataclass
class RrfBenchSection:
    """``bench.*`` of bench_rrf."""

    scenes: List[str] = field(default_factory=lambda: ["cornell_box", "cornell_glossy", "textured_room"])
    # Mitsuba XML scenes benchmarked after ``scenes``: paths to FILE.xml, each with its boxes in
    # FILE.boxes.json beside it ({"light_box": .., "camera_box": .., "target_box": .., "fov_range"?: ..}).
    xml_scenes: List[str] = field(default_factory=list)
    # Training budgets: debug (the debug preset's data/model/partition/train sections), default (this
    # run's own sections), or the name of another configs/preset file. The last one listed is the
    # scene's main model (errors, rates, timings).
    budgets: List[str] = field(default_factory=lambda: ["debug", "default"])
    targets: Dict[str, float] = field(default_factory=lambda: {"cornell_box": 0.01, "cornell_glossy": 0.03,
                                                               "textured_room": 0.03})
    test_image_size: int = 96  # full test images (capped by camera.width/height); refs at data.spp
    matmul_size: int = 2048
    rate_repeats: int = 15
    gather_repeats: int = 3
    # Path-tracing ladder (each rung pt_repeats times); stops early once below the RRF's error (and
    # >= pt_min_spp); beyond its top, relMSE ~ 1/spp is extrapolated (see report.ladder.equal_error_fit).
    spp_ladder: List[int] = field(default_factory=lambda: [1, 2, 4, 8, 16, 32, 64])
    pt_repeats: int = 3
    pt_min_spp: int = 4
    # Equal-quality errors on the pixels [::eq_stride, ::eq_stride] (times always for the whole frame):
    # the reference (spp, top level) then costs 1/eq_stride^2 per spp, so it can have more spp.
    eq_stride: int = 2
    target_rate_fraction: float = 0.3
    target_speedup: float = 300.0
    # leaf blending: the renderer's traversal + rrf stages in motion with blending, at most this many
    # times those without it (the same frames, interleaved)
    target_blend_cost: float = 1.3
    extra_models: List[str] = field(default_factory=list)  # more run dirs for the size-vs-error plot
    # Training sections of named budgets as Hydra composes them (configs/bench_rrf.yaml: debug = the
    # debug preset's data, model, partition, train).
    budget_sections: Dict[str, Any] = field(default_factory=dict)
    optim: OptimizerRaceConfig = field(default_factory=OptimizerRaceConfig)
    user_split: UserSplitConfig = field(default_factory=UserSplitConfig)


@dataclass
class BenchRrfConfig(Sections):
    spp: int = 4096  # equal-quality reference (independent seed) on every bench.eq_stride-th pixel
    resume: bool = True  # of models trained on demand
    bench: RrfBenchSection = field(default_factory=RrfBenchSection)


# Off the exactly symmetric default Cornell camera (world units): there the rays along the image
# diagonals hit the seams where two wall rectangles meet and miss both ("crack" pixels that come back as
# background inside the box), which no reprojection can predict. Slightly off that pose there are none.
CAMERA_OFFSET = (0.013, 0.007, 0.0)


@dataclass
class ReprojectBenchSection:
    """``bench.*`` of bench_reproject."""

    out_dir: str = "runs/bench_reproject/${now:%Y-%m-%d_%H-%M-%S}"
    scenarios: List[Scenario] = field(default_factory=lambda: list(Scenario))
    # Target max screen displacement between I-frames, px at speed_reference_width (scaled with camera.width).
    speeds: Dict[str, float] = field(default_factory=lambda: {"slow": 3.0, "moderate": 10.0, "fast": 30.0})
    speed_reference_width: int = 256
    camera_offset: List[float] = field(default_factory=lambda: list(CAMERA_OFFSET))  # off the symmetric pose (cracks)
    run_speeds: List[str] = field(default_factory=lambda: ["slow", "moderate", "fast"])  # keys of speeds to run
    ns: List[int] = field(default_factory=lambda: [2, 4, 8])
    methods: List[BFrameMethod] = field(default_factory=lambda: list(BFrameMethod))
    ffmpeg: bool = True  # minterpolate (skipped anyway when no ffmpeg binary is found)
    flip: bool = True
    repeats: int = 5  # timed runs per measurement after one warm-up
    calibrate_steps: int = 5  # secant steps scaling a motion to its target displacement
    calibrate_tolerance: float = 0.02  # relative
    ablation: bool = True
    ablation_scenario: Scenario = Scenario.both
    ablation_speed: str = "moderate"
    ablation_ns: List[int] = field(default_factory=lambda: [4, 8])
    glossy: bool = True
    glossy_scene: str = "cornell_glossy"
    glossy_compare_scene: str = "cornell_box"
    # Light path between the I-frames (world, inside the Cornell light box): low and in front, sweeping
    # sideways, so the gold box's front face shows a highlight that moves across it.
    glossy_light_start: List[float] = field(default_factory=lambda: [-0.4, 0.35, 0.5])
    glossy_light_end: List[float] = field(default_factory=lambda: [0.4, 0.35, 0.5])
    glossy_n: int = 4
    glossy_run_dir: Optional[str] = None  # trained model of glossy_scene; None: obtain_model's cache
    timing: bool = True
    timing_size: int = 512
    timing_scenario: Scenario = Scenario.both
    timing_speed: str = "moderate"  # the world motion calibrated at camera.width, rendered at timing_size
    timing_n: int = 4
    timing_render_repeats: int = 5
    timing_reference_spp: int = 256
    timing_reference_repeats: int = 1
    # Anti-aliased variant: colour supersampled aa_supersample^2 per pixel (G-buffer, flows at pixel centres);
    # 0 or 1 disables it. Same world motions as the main cases.
    aa_supersample: int = 3
    aa_speeds: List[str] = field(default_factory=lambda: ["moderate"])
    aa_ns: List[int] = field(default_factory=lambda: [4])
    plots: bool = True


@dataclass
class BenchReprojectConfig(Sections):
    resume: bool = True  # of models trained on demand
    bench: ReprojectBenchSection = field(default_factory=ReprojectBenchSection)


@dataclass
class ScalingSection:
    """``scaling.*`` of bench_scaling."""

    costs: List[ScalingCost] = field(default_factory=lambda: list(ScalingCost))
    resolutions: List[int] = field(default_factory=lambda: [64, 128, 256, 512])
    size: int = 256  # frame size of the partitions and lights sweeps
    partitions: List[int] = field(default_factory=lambda: [1, 4, 16, 64, 256])  # powers of two
    lights: List[int] = field(default_factory=lambda: [1, 2, 4, 8, 16])
    ns: List[int] = field(default_factory=lambda: [2, 3, 4, 6, 8])
    bframe_size: int = 256
    bframe_repeats: int = 5
    hidden: List[int] = field(default_factory=lambda: [20, 10])
    leaves: int = 64  # partitions of the model in the resolution and lights sweeps
    attributes: List[str] = field(default_factory=lambda: ["position", "light", "normal", "diffuse"])


@dataclass
class BenchScalingConfig(Sections):
    scaling: ScalingSection = field(default_factory=ScalingSection)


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
}


def register() -> None:
    """Register every command's schema with Hydra's ConfigStore as ``<command>_schema`` (idempotent)."""
    for name, node in SCHEMAS.items():
        ConfigStore.instance().store(name=f"{name}_schema", node=node)


register()
