"""B-frames by bidirectional scene reprojection:
``python -m experiments.interpolate prev=A.exr next=B.exr n=N out_dir=DIR [reproject.eps1=0.5 ...]``.

Writes DIR/b_K.exr (R, G, B, fail, rejected) for K = 1..N-1, DIR/interpolate.json and, unless
``png=false``, each B-frame's tone-mapped preview DIR/b_K.png (``frames.preview``); on bad input exits
with status 2 and one ``error: ...`` line on stderr, writing nothing (reproject.run).
"""
from __future__ import annotations

import hydra

from experiments import config as _schema  # noqa: F401  (registers the structured config)
from experiments.common import entry, one_line_errors


def write_bframe_previews(out_dir, ks) -> list:
    """DIR/b_K.png beside each written DIR/b_K.exr, from the radiance the frame file holds; a failure
    removes the previews already written."""
    from pathlib import Path

    from frames.exr import RGB, read_frame, stack
    from frames.preview import write_previews

    paths = [Path(out_dir) / f"b_{k}.exr" for k in ks]
    return write_previews(paths, (stack(read_frame(p, required=RGB), RGB) for p in paths))


@hydra.main(config_path="../configs", config_name="interpolate", version_base=None)
@one_line_errors
def main(cfg) -> None:
    from report.provenance import package_versions, resolved_config
    from reproject.run import run_from_config

    record = run_from_config(cfg, extra={"seed": int(cfg.seed), "versions": package_versions(),
                                         "config": resolved_config(cfg)})
    if cfg.png:
        write_bframe_previews(cfg.out_dir, [f["k"] for f in record["frames"]])
    fails = ", ".join(f"{f['fail_fraction']:.4f}" for f in record["frames"]) or "-"
    ms = ", ".join(f"{f['ms']:.2f}" for f in record["frames"]) or "-"
    print(f"wrote {len(record['frames'])} B-frames to {cfg.out_dir} (fail fraction {fails}; ms {ms})")


if __name__ == "__main__":
    entry(main, "interpolate")
