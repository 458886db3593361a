"""The config sections every command schema is built from (scene, camera, backend, data, model, partition,
train, render, reproject, animate), their option enums, and the shared job-key helpers; the command
schemas are in ``experiments.config`` (run commands, the registry) and ``experiments.bench_schemas``."""
from __future__ import annotations

import dataclasses
import enum
import typing
from dataclasses import dataclass, field
from typing import Any, List, Optional

from experiments.schema_keys import field_help, first_clause, key, section
from reproject.checks import Fallback, SearchFields, config_key


class Variant(enum.StrEnum):
    """Mitsuba variant; auto: llvm_ad_rgb where a usable libLLVM is found, else scalar_rgb."""

    auto = "auto"
    llvm_ad_rgb = "llvm_ad_rgb"
    scalar_rgb = "scalar_rgb"


class SplitRule(enum.StrEnum):
    """Where a kd-tree leaf splits (rrf.model.partition.SPLIT_RULES)."""

    box = "box"
    samples = "samples"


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
    # Not part of the model cache key either: a limit of the machine (rrf.model.ensemble.leaf_cap).
    memory_gb: Optional[float] = key(None, "memory (GB) the leaf caps and the data and model estimates are held to; null: what the machine has available")


@dataclass
class MovableConfig:
    """One movable object and the range of its pose (rrf.scene.poses converts and checks it)."""

    object: str = key("???", "the object's id in the scene, or a spot light's emitter id")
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

    name: str = key("cornell_box", "a built-in scene (cornell_box, cornell_glossy, textured_room, plant, kitchen), or xml")
    path: Optional[str] = key(None, "Mitsuba 3 XML file for name=xml")
    light_box: Optional[List[List[Any]]] = key(None, "[[x0,y0,z0],[x1,y1,z1]] of the trained lights; null: the scene's")
    camera_box: Optional[List[List[Any]]] = key(None, "box of the trained camera origins; null: the scene's")
    target_box: Optional[List[List[Any]]] = key(None, "box of the trained camera targets; null: the scene's")
    # Not part of the model cache key: portals change how the direct light is sampled, not the model.
    portals: Optional[List[Any]] = key(None, "window rectangles an environment light is sampled through, each four corners [[x,y,z] x 4] in order; null: the sidecar's; []: none")
    movable_lights: Optional[List[str]] = key(None, "ids of the XML scene's point lights a frame moves (several under scene.light_box; the others stay as placed)")
    light_boxes: Any = key(None, "{id: [[x0,y0,z0],[x1,y1,z1]]}: XML point lights that move, each in its own box; null: the sidecar's")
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
    train_lights: int = key(48, "lights of the training views")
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
    # rrf.model.ensemble.leaf_errors.excess_se: a leaf on tens of samples cannot tell a small excess from their spread.
    noise_z: float = key(0.0, "also stop a leaf whose squared error exceeds the noise_factor allowance by at most this many standard errors; 0: off")
    min_samples: int = key(1024, "fewest training samples each child of a split must keep")
    # rrf.model.ensemble.leaf_errors: such a leaf is judged on its held-out samples against its ancestors' noise floor.
    holdout_share: float = key(0.0, "share of the training samples no leaf trains on, to judge the leaves with too few validation samples; 0: off")
    # Safety caps. Null derives them from the data and the machine (rrf.model.ensemble.leaf_cap), so the
    # error and the noise end the fit; either way metrics.json fit_report.limits states them.
    max_depth: Optional[int] = key(None, "deepest kd-tree level; null: a safety bound no budgeted tree reaches")
    max_leaves: Optional[int] = key(None, "most leaves; null: what half the available memory holds")
    time_budget_s: Optional[float] = key(3600.0, "no partition round starts that the measured time per leaf projects past this many fit seconds; null: no limit")
    overlap: float = key(0.1, "a leaf's training box grows by this fraction of its extent per side")
    # rrf.model.partition.SPLIT_RULES; docs/results/training.md measures both.
    split_rule: SplitRule = key(SplitRule.samples, "where a leaf splits: box (its box's middle) or samples (the middle of its samples' bounding box)")
    # rrf.realtime.starving: views aimed at each starving leaf, bounded by the data cap and the time budget.
    starving_views: int = key(0, "training views added per starving leaf (too few samples to split), then the fit resumed; 0: off")
    # rrf.realtime.data_growth: rounds of views sized to each starving leaf's deficit, bounded by the data and time caps.
    grow_data: bool = key(False, "add training views aimed at the leaves a split would starve, in rounds, until they split or the caps end it")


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
    # Fixed area, constant and environment lights (rrf.scene.lights); point and spot lights are exact.
    direct_spp: int = key(6, "shadow samples per pixel of each area light, the same pattern every frame")
    environment_spp: int = key(8, "samples per pixel of each environment or constant emitter, the same pattern every frame")
    penumbra_spp: int = key(16, "more shadow samples of a rectangle or small-mesh area light where the first direct_spp disagree (0: none)")


@dataclass
class AnimateSection:
    """The animated sequence of the main job: frames, motion, references, output."""

    frames: int = key(48, "frames shown (I- and B-frames)")
    fps: int = key(24, "frame rate of the video")
    n: int = key(4, "an I-frame every n frames, n - 1 B-frames between")
    reference_every: int = key(8, "a path-traced reference for every k-th frame")
    reference_spp: int = key(256, "samples per pixel of those references")
    # Sweeps are in scene units (rrf.scene.extent.length_unit): a world unit in a built-in room, half the
    # largest side of the bounding box of an XML scene, so a scene in millimetres moves as much as in metres.
    camera_sweep: float = key(0.35, "scene units the camera moves sideways over the sequence (clipped to its box)")
    light_sweep: float = key(0.3, "scene units the light moves over the sequence (clipped to its box)")
    # The main job declares the scene's movable object (configs/animate.yaml: scene.movable_builtin), so
    # the motion must stay inside the declared range (Cornell rooms: slides up to 0.32; rrf.scene.motion).
    object_sweep: float = key(0.3, "a Cornell room's own movable object: its slide along z, scene units (it turns "
                                   "120 deg per unit)")
    # Every object of scene.movable but a Cornell room's own, the generated rooms' own included, crosses the
    # middle object_span of its declared range (rrf.scene.motion.span_of).
    object_span: float = key(0.8, "share of its declared range (offset box, angle) each other movable object crosses, in (0, 1]")
    # The fast mode re-renders only unconverged pixels; its silhouettes rule is fast_silhouettes.
    compare_fast: bool = key(True, "with a rejection rule on, also time and score the B-frames with the rules off")
    fast_silhouettes: str = key("mix", "the fast mode's reproject.silhouettes rule: nearer or mix")
    # One launch per interval traces every B-frame's ray at its own state with nothing moved
    # (rrf.scene.interval_trace); a scene it does not cover keeps one launch per B-frame.
    one_launch: bool = key(True, "re-render an interval's B-frame pixels in one Mitsuba launch; false: move the "
                                 "scene to each B-frame and trace it")
    rerender_rounds: int = key(0, "after the sequence, interleaved rounds timing its B-frames' re-render in one launch "
                                  "and per frame; 0: off")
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


@dataclass
class TrainingSections:
    """The sections of every command that trains an RRF or finds it in the model cache (their keys are
    the cache's key: rrf.realtime.runs.TRAINING_SECTIONS), with the seed and the progress switch."""

    scene: SceneConfig = section(SceneConfig)
    backend: BackendConfig = section(BackendConfig)
    data: DataConfig = section(DataConfig)
    model: ModelConfig = section(ModelConfig)
    partition: PartitionConfig = section(PartitionConfig)
    train: TrainConfig = section(TrainConfig)
    seed: int = _seed()
    progress: bool = _progress()
