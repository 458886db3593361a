"""B-frames by bidirectional scene reprojection:
``python -m experiments.interpolate prev=A.exr next=B.exr n=N out_dir=DIR [reproject.eps1=0.5 ...]``.

Writes DIR/b_K.exr (R, G, B, fail) for K = 1..N-1 and DIR/interpolate.json; on bad input exits
with status 2 and one ``error: ...`` line on stderr, writing nothing (reproject.run).
"""
from __future__ import annotations

import hydra

from experiments import config as _schema  # noqa: F401  (registers the structured config)
from experiments.common import entry, one_line_errors


@hydra.main(config_path="../configs", config_name="interpolate", version_base=None)
@one_line_errors
def main(cfg) -> None:
    from report.provenance import package_versions, resolved_config
    from reproject.run import run_from_config

    record = run_from_config(cfg, extra={"seed": int(cfg.seed), "versions": package_versions(),
                                         "config": resolved_config(cfg)})
    fails = ", ".join(f"{f['fail_fraction']:.4f}" for f in record["frames"]) or "-"
    ms = ", ".join(f"{f['ms']:.2f}" for f in record["frames"]) or "-"
    print(f"wrote {len(record['frames'])} B-frames to {cfg.out_dir} (fail fraction {fails}; ms {ms})")


if __name__ == "__main__":
    entry(main, "interpolate")
