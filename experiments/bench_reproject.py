"""Benchmark of B-frame reprojection against frames rendered at t + alpha:
``python -m experiments.bench_reproject [bench.ns=[2,4] bench.speeds={slow:3} camera.width=.. ...]``.

Camera, object and combined motions at calibrated screen speeds, the bidirectional method and every
baseline against ground truth from the deterministic RRF renderer, an initialisation ablation, the
glossy-highlight limitation and a B-frame / I-frame / path-tracer timing; ``bench.reproject`` says
what each part measures. Outputs in the run directory (``bench.out_dir``, Hydra's run dir):
results.json, results.csv, summary.md (also printed), plots/ and glossy/, written atomically.
"""
from __future__ import annotations

import hydra

from experiments.common import entry, one_line_errors
from experiments import config as _schema  # noqa: F401  (registers the structured configs)
from experiments.bench_schemas import BFrameMethod, CAMERA_OFFSET, Scenario  # noqa: F401  (the schema)
from experiments.bench_schemas import BenchReprojectConfig as BenchConfig, ReprojectBenchSection as BenchSection  # noqa: F401


def run_bench(cfg, out_dir=None, log=print) -> dict:
    from bench.reproject import run_bench as run

    return run(cfg, out_dir, log)


@hydra.main(config_path="../configs", config_name="bench_reproject", version_base=None)
@one_line_errors
def main(cfg) -> None:
    from hydra.core.hydra_config import HydraConfig

    run_bench(cfg, HydraConfig.get().runtime.output_dir)


if __name__ == "__main__":
    entry(main, "bench_reproject")
