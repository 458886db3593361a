"""How loading a user's XML scene scales with its shapes: ``python -m experiments.bench_scene_load
[preset=debug] [scene_load.counts=[100,1000]]``.

Writes synthetic rooms of N shapes (``bench.scene_load``), times each stage of ``load_scene`` at each
N and writes ``results.json``, ``report.md`` and ``scene_load.png`` into the run directory
(``runs/bench_scene_load/<time>``).
"""
from __future__ import annotations

import hydra

from experiments.common import entry, one_line_errors
from experiments import config as _schema  # noqa: F401  (registers the structured configs)


@hydra.main(config_path="../configs", config_name="bench_scene_load", version_base=None)
@one_line_errors
def main(cfg) -> None:
    from hydra.core.hydra_config import HydraConfig

    from bench.scene_load import run_scene_load

    run_scene_load(cfg, HydraConfig.get().runtime.output_dir)


if __name__ == "__main__":
    entry(main, "bench_scene_load")
