"""How each cost scales: ``python -m experiments.bench_scaling [preset=debug] [scaling.resolutions=[64,128]] ...``.

Resolution, partitions, lights and B-frames per I-frame interval, each a log-log fit ``ms ~ c x^p`` per
series; the sweeps and what they measure are described in ``bench.scaling``. Writes ``results.json``
and ``scaling.png`` into the run directory (``runs/bench_scaling/<time>``) and prints a table with the
exponents. ``python -m experiments.gather DIR`` adds its rows to a results table.
"""
from __future__ import annotations

import hydra

from experiments.common import entry, one_line_errors
from experiments import config as _schema  # noqa: F401  (registers the structured configs)
from experiments.bench_schemas import ScalingCost, ScalingSection  # noqa: F401  (the schema)


def run_scaling(cfg, run_dir: str) -> dict:
    from bench.scaling import run_scaling as run

    return run(cfg, run_dir)


@hydra.main(config_path="../configs", config_name="bench_scaling", version_base=None)
@one_line_errors
def main(cfg) -> None:
    from hydra.core.hydra_config import HydraConfig

    run_scaling(cfg, HydraConfig.get().runtime.output_dir)


if __name__ == "__main__":
    entry(main, "bench_scaling")
