"""The paper's stage table for the built-in scenes: ``python -m experiments.bench_stages [preset=debug]
[bench.scenes=[cornell_box,plant]] ['+bench.budgets={plant:reduced}']``.

Per scene its model (the model cache, trained when missing), then every scene's frame at camera.width
x camera.height in motion, in interleaved rounds: G-buffer, direct, traversal, RRF ms, fps, model MB,
leaves, beside the paper's rows (``bench.stages``). Writes ``results.json`` and ``stages.md`` into the
run directory (``runs/bench_stages/<time>``).
"""
from __future__ import annotations

import hydra

from experiments.common import entry, one_line_errors
from experiments import config as _schema  # noqa: F401  (registers the structured configs)


@hydra.main(config_path="../configs", config_name="bench_stages", version_base=None)
@one_line_errors
def main(cfg) -> None:
    from hydra.core.hydra_config import HydraConfig

    from bench.stages import run_stages

    run_stages(cfg, HydraConfig.get().runtime.output_dir)


if __name__ == "__main__":
    entry(main, "bench_stages")
