"""The main job: ``python -m experiments.animate`` (scene, n, sizes... as Hydra overrides).

Trains an RRF for the scene (or reuses the cached model, or ``run_dir=DIR``), renders an animated
sequence with RRF I-frames and reprojected B-frames, compares frames with path-traced references
and writes frames, a video, plots, ``metrics.json`` and ``report.md`` under ``animate.out_dir``
(the body: sequence.main_job).
"""
from __future__ import annotations

import hydra

from experiments import config as _schema  # noqa: F401  (registers the structured configs)
from experiments.common import entry, one_line_errors


def run_animate(cfg) -> dict:
    from report.provenance import package_versions, resolved_config
    from rrf.realtime.from_config import init_backend, load_scene_from_config, obtain_model
    from rrf.realtime.renderer import set_direct_spp
    from sequence.main_job import check_motion_range, check_settings, run_main_job

    check_settings(resolved_config(cfg)["animate"])
    info = init_backend(cfg)
    scene = load_scene_from_config(cfg.scene)  # completes an XML scene's boxes in cfg first
    config = resolved_config(cfg)
    check_motion_range(scene, config)  # before any training: the motion must stay in the declared ranges
    set_direct_spp(scene, config["render"])  # and the sample counts must be valid
    model, train_metrics, model_dir = obtain_model(cfg, scene)
    record = {"backend": info.variant, "versions": package_versions(), "config": config}
    return run_main_job(scene, model, train_metrics, model_dir, config, record)


@hydra.main(config_path="../configs", config_name="animate", version_base=None)
@one_line_errors
def main(cfg) -> None:
    run_animate(cfg)


if __name__ == "__main__":
    entry(main, "animate")
