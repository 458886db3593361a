"""Typed configuration defaults for every entry point (Hydra structured configs), in one place.

YAML files under ``configs/`` only select groups and state small deltas; unknown keys are rejected
because these dataclasses make every config node a closed struct.

Nested lists (boxes, several lights) are typed ``List[List[Any]]``: OmegaConf rejects an integer such
as ``0`` inside a ``List[List[float]]``, so ``scene.light_box=[[0,0,0],[1,1,1]]`` would fail. Their
consumers convert and validate them (``rrf.scene.validate_box``, ``np.asarray(..., float64)``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional

from hydra.core.config_store import ConfigStore


@dataclass
class BackendConfig:
    variant: str = "auto"  # auto | llvm_ad_rgb | scalar_rgb
    threads: int = 0  # Dr.Jit worker threads; 0 = all cores
    # JAX devices the leaf training is sharded over along the leaf axis (rrf.sharding): 0 = one device,
    # unsharded; n >= 1 = the first n devices; -1 = all of jax.devices(). (Not part of the model cache key.)
    devices: int = 0


@dataclass
class SceneConfig:
    name: str = "cornell_box"  # a built-in scene, or xml
    path: Optional[str] = None  # Mitsuba 3 XML file for name=xml
    light_box: Optional[List[List[Any]]] = None  # [[x0,y0,z0],[x1,y1,z1]]; None: the scene's default
    camera_box: Optional[List[List[Any]]] = None
    target_box: Optional[List[List[Any]]] = None


@dataclass
class CameraConfig:
    origin: Optional[List[float]] = None  # None: the scene's default camera
    target: Optional[List[float]] = None
    up: List[float] = field(default_factory=lambda: [0.0, 1.0, 0.0])
    fov: Optional[float] = None  # horizontal, degrees
    width: int = 256
    height: int = 256


@dataclass
class DataConfig:
    """Training data: lights x cameras views of ``width`` x ``height`` pixel-centre samples."""

    train_lights: int = 24
    train_cameras: int = 6
    val_lights: int = 4
    val_cameras: int = 2
    test_lights: int = 4
    test_cameras: int = 2
    width: int = 48
    height: int = 48
    # 512, not 256: the targets' Monte Carlo noise dominates the measured test error. cornell_box
    # (bench_rrf, scene v2): 256 spp -> test relMSE 0.0109 of which 0.0087 is the test reference's own
    # noise (16 leaves); 512 spp -> 0.0053 (noise 0.0044, 59 leaves), for 2x the data time.
    spp: int = 512
    views_per_shard: int = 8
    cache_dir: str = ".cache/datasets"


@dataclass
class ModelConfig:
    hidden: List[int] = field(default_factory=lambda: [20, 10])
    # Sizes tried smallest first until the error target is met (empty: only ``hidden``).
    grow: List[List[int]] = field(default_factory=list)
    attributes: Optional[List[str]] = None  # None: chosen from the scene's data


@dataclass
class PartitionConfig:
    error_threshold: float = 0.05  # leaf validation relative error to stop splitting
    min_samples: int = 256
    max_depth: int = 6
    max_leaves: int = 64
    overlap: float = 0.1  # expanded training box, fraction of the leaf extent per side


@dataclass
class TrainConfig:
    # Adam by default: on 2 CPU cores Levenberg-Marquardt costs ~4.5 s per iteration for 8 leaves x
    # 4096 samples (J^T J of ~500 parameters), Adam ~10 ms per full-batch step. lm is the paper's.
    optimizer: str = "adam"  # adam | lm
    iterations: int = 1500  # Adam steps per partition round, or LM iterations
    learning_rate: float = 1e-2
    max_samples_per_leaf: int = 4096


@dataclass
class ReprojectConfig:
    iterations: int = 3
    eps1: float = 0.5  # residual tolerance, pixels
    eps2: float = 0.05  # relative depth tolerance (|zf - zb| < eps2 * max(zf, zb))
    init_plain: bool = True
    init_dual: bool = True
    init_latest: bool = True
    fallback: str = "residual"  # residual (library callers may pass a re-render callback instead)
    # Colour of failed pixels: residual (the lower-residual search) or farther (the search that ended
    # on the farther surface: +1.1-2.4 dB on moderate/fast camera motion in bench_reproject).
    fill: str = "residual"


@dataclass
class RenderConfig:
    repeats: int = 5  # timed renders after one warm-up; stage times are medians


@dataclass
class AnimateConfig:
    frames: int = 48  # frames shown (I- and B-frames)
    fps: int = 24
    n: int = 4  # an I-frame every n frames, n - 1 B-frames between
    reference_every: int = 8  # path-traced reference for every k-th frame
    reference_spp: int = 256
    camera_sweep: float = 0.35  # world units the camera moves sideways over the sequence
    light_sweep: float = 0.3
    # The RRF is trained with objects at rest: a moved object's indirect light is extrapolated, so
    # its error grows with the move (measured: relMSE 0.005 at rest, 0.2 after a 0.25 move).
    object_sweep: float = 0.1
    out_dir: str = "runs/animate"


@dataclass
class Config:
    """Every entry point reads this one schema; each uses the sections it needs."""

    scene: SceneConfig = field(default_factory=SceneConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    backend: BackendConfig = field(default_factory=BackendConfig)
    data: DataConfig = field(default_factory=DataConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    partition: PartitionConfig = field(default_factory=PartitionConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    render: RenderConfig = field(default_factory=RenderConfig)
    reproject: ReprojectConfig = field(default_factory=ReprojectConfig)
    animate: AnimateConfig = field(default_factory=AnimateConfig)
    seed: int = 0
    # Job keys (DESIGN.md command lines).
    light: Optional[List[float]] = None  # point light position; None: the scene's default
    lights: Optional[List[List[Any]]] = None  # several lights (render_rrf), by linearity
    light_colors: Optional[List[List[Any]]] = None  # RGB relative to the trained light
    spp: int = 256  # reference samples per pixel
    out: Optional[str] = None  # output frame file
    run_dir: Optional[str] = None  # trained model directory (render_rrf, animate)
    resume: bool = True
    prev: Optional[str] = None
    next: Optional[str] = None
    n: int = 2
    out_dir: Optional[str] = None


def register() -> None:
    """Register the schema with Hydra's ConfigStore as ``schema`` (idempotent)."""
    ConfigStore.instance().store(name="schema", node=Config)


register()
