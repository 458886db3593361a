"""Benchmark the RRF against its targets (``bench.targets``, ``bench.target_*``):
``python -m experiments.bench_rrf`` (``preset=debug`` for a smoke test; ``bench.scenes=[cornell_box]``
for one scene).

Per scene (trained models come from the same cache as ``experiments.animate``, ``runs/models/``; missing
ones are trained now): test-split indirect relMSE beside the reference noise, RRF evaluation GFLOP/s
at ``camera.width`` x ``camera.height`` against jnp.dot and a dense MLP, equal-quality time against
Mitsuba's path tracer, training times per budget, the per-stage table; plus LM against Adam on one
small problem. Writes ``results.json`` (with the resolved config, package versions and backend),
``report.md`` and plots into the run directory (``runs/bench_rrf/<time>``), and prints the report.
Targets are reported, not asserted. The body is ``bench.rrf_run``.
"""
from __future__ import annotations

import hydra

from experiments.common import entry, one_line_errors
from experiments import config as _schema  # noqa: F401  (registers the structured configs)
from experiments.bench_schemas import OptimizerRaceConfig, RrfBenchSection as BenchConfig  # noqa: F401  (the schema)


def run_bench(cfg, run_dir: str) -> dict:
    from bench.rrf_run import run_bench as run

    return run(cfg, run_dir)


@hydra.main(config_path="../configs", config_name="bench_rrf", version_base=None)
@one_line_errors
def main(cfg) -> None:
    from hydra.core.hydra_config import HydraConfig

    run_bench(cfg, HydraConfig.get().runtime.output_dir)


if __name__ == "__main__":
    entry(main, "bench_rrf")
