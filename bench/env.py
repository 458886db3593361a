"""What a benchmark run takes from its command: the entry point (``experiments``) builds a
:class:`CommandEnv` from its config glue and passes it in, so ``bench`` never imports the entry points."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable


@dataclass(frozen=True)
class CommandEnv:
    backend: str  # the Mitsuba variant in use (the backend is initialised before the run)
    record: dict  # provenance for results files: {"config": resolved config, "versions": package versions}
    load_scene: Callable[[Any], Any]  # scene config section -> rrf.scene.load.LoadedScene
    obtain_model: Callable[[Any, Any], tuple]  # (cfg, scene) -> (RRFModel, training metrics, run dir)
    camera: Callable[[Any, Any], Any]  # (camera config section, scene) -> rrf.scene.camera.Camera
