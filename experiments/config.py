"""Typed configuration defaults for every entry point (Hydra structured configs): the run commands'
schemas here, the benchmark commands' in ``experiments.bench_schemas``, the sections both are built from
in ``experiments.schema_sections``, and the registry of all of them (``SCHEMAS``, ``register``) here.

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

from dataclasses import dataclass
from typing import Any, List, Optional

from hydra.core.config_store import ConfigStore

from experiments.bench_schemas import (BenchReprojectConfig, BenchRrfConfig, BenchScalingConfig, BenchSceneLoadConfig,
                                       BenchStagesConfig)
from experiments.schema_keys import key, section
from experiments.schema_sections import (AnimateSection, BackendConfig, CameraConfig, PoseConfig, RenderConfig,
                                         ReprojectConfig, SceneConfig, TrainingSections, _light, _out, _png, _progress,
                                         _recorded_seed, _resume, _seed)


# Job keys (docs/design.md command lines), each in the schemas of the commands that read it.


@dataclass
class TrainRrfConfig(TrainingSections):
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
class AnimateConfig(TrainingSections):
    camera: CameraConfig = section(CameraConfig)
    render: RenderConfig = section(RenderConfig)
    reproject: ReprojectConfig = section(ReprojectConfig)
    animate: AnimateSection = section(AnimateSection)
    run_dir: Optional[str] = key(None, "trained run directory; null: the model cache (trained on demand)")
    resume: bool = _resume("the cache's state (a model trained on demand)")


@dataclass
class CompareConfig:
    """``python -m experiments.compare A.exr REF.exr [out=FILE.png]``: no scene, model or backend sections."""

    a: Optional[str] = key(None, "frame file to score (or the first path on the command line)", required=True)
    ref: Optional[str] = key(None, "reference frame file (or the second path)", required=True)
    out: Optional[str] = key(None, "side-by-side picture FILE.png (and FILE.png.json); null: print only")



@dataclass
class ClusterSection:
    """One scene's data and fit over the jobs of an array (rrf.realtime.distributed, docs/cluster.md)."""

    stage: str = key("all", "all (one process), data (array), top, subtrees (array) or merge")
    job: int = key(0, "this job's index in its array, 0..jobs-1")
    jobs: int = key(1, "jobs in the array: each makes every jobs-th shard or subtree")
    top_depth: int = key(2, "kd-tree splits fitted in one process before the subtrees go to the jobs")
    run_dir: str = key("runs/train_rrf_cluster/${scene.name}", "the run directory every stage and job shares")


@dataclass
class TrainRrfClusterConfig(TrainRrfConfig):
    cluster: ClusterSection = section(ClusterSection)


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
    "train_rrf_cluster": TrainRrfClusterConfig,
    "bench_scene_load": BenchSceneLoadConfig,
    "bench_stages": BenchStagesConfig,
}


def register() -> None:
    """Register every command's schema with Hydra's ConfigStore as ``<command>_schema`` (idempotent)."""
    for name, node in SCHEMAS.items():
        ConfigStore.instance().store(name=f"{name}_schema", node=node)


register()
