"""Train an RRF: ``python -m experiments.train_rrf scene=NAME`` (or ``scene=xml scene.path=FILE.xml
scene.light_box=.. scene.camera_box=.. scene.target_box=..``).

The run directory (Hydra's, default ``runs/train_rrf/<scene>``) receives the model, ``metrics.json``
and the resolved ``config.yaml``; rerunning the same command reuses the cached dataset and resumes an
interrupted fit.
"""
from __future__ import annotations

import hydra

from experiments import config as _schema  # noqa: F401  (registers the structured config)
from experiments.common import entry, one_line_errors


def run_train(cfg, run_dir: str) -> dict:
    import jax
    from omegaconf import OmegaConf

    from frames.atomic import write_atomic
    from report.provenance import package_versions, resolved_config
    from rrf.realtime.from_config import init_backend, load_scene_from_config
    from rrf.realtime.training import stop_summary, train_scene

    info = init_backend(cfg)
    scene = load_scene_from_config(cfg.scene)
    metrics = train_scene(
        scene, cfg, run_dir, scene_config=resolved_config(cfg.scene),
        extra_meta={"seed": int(cfg.seed), "backend": info.variant, "jax_backend": jax.default_backend(),
                    "versions": package_versions(), "config": resolved_config(cfg)},
    )
    # written last: a run stopped by bad input leaves nothing behind (experiments.common.one_line_errors)
    write_atomic(f"{run_dir}/config.yaml", lambda tmp: OmegaConf.save(cfg, tmp, resolve=True))
    print(
        f"trained {metrics['num_partitions']} partitions, {metrics['num_params']} parameters "
        f"({metrics['model_bytes'] / 1e6:.3f} MB), attributes {metrics['attributes']}; "
        f"val relMSE {metrics['val_relmse_indirect']:.4f}, test relMSE {metrics['test_relmse_indirect']:.4f}; "
        f"data {metrics['datagen_s']:.1f} s, training {metrics['train_s']:.1f} s -> {run_dir}"
    )
    if stop_summary(metrics):
        print(stop_summary(metrics))
    c = metrics["coverage"]["train"]
    print(f"training coverage ({c['layout']}): {c['samples']} samples from {c['views']} views, {c['distinct_lights']} "
          f"distinct lights, {c['distinct_cameras']} distinct cameras, fov {c['fov_range'][0]:.1f}-{c['fov_range'][1]:.1f} deg")
    return metrics


@hydra.main(config_path="../configs", config_name="train_rrf", version_base=None)
@one_line_errors
def main(cfg) -> None:
    from hydra.core.hydra_config import HydraConfig

    run_train(cfg, HydraConfig.get().runtime.output_dir)


if __name__ == "__main__":
    entry(main, "train_rrf")
