"""Train an RRF with one scene's data and fit spread over the jobs of an array (docs/cluster.md).

``cluster.stage=all`` (the default) runs every stage in one process; on a cluster the stages run in
turn, the arrays through Hydra's submitit launcher, all into one ``cluster.run_dir``:

    python -m experiments.train_rrf_cluster -m hydra/launcher=slurm cluster.stage=data cluster.jobs=8 'cluster.job=range(0,8)'
    python -m experiments.train_rrf_cluster cluster.stage=top
    python -m experiments.train_rrf_cluster -m hydra/launcher=slurm cluster.stage=subtrees cluster.jobs=4 'cluster.job=range(0,4)'
    python -m experiments.train_rrf_cluster cluster.stage=merge

The merge writes what ``train_rrf`` writes (``model.npz``, ``metrics.json``, ``config.yaml``).
"""
from __future__ import annotations

import hydra

from experiments import config as _schema  # noqa: F401  (registers the structured config)
from experiments.common import entry, one_line_errors


def run_cluster_stage(cfg) -> dict:
    import jax
    from omegaconf import OmegaConf

    from frames.atomic import write_atomic
    from report.provenance import package_versions, resolved_config
    from rrf.realtime import distributed
    from rrf.realtime.from_config import init_backend, load_scene_from_config
    from rrf.realtime.training import stop_summary

    c = cfg.cluster
    distributed.check_job(str(c.stage), int(c.job), int(c.jobs))  # bad input fails before Mitsuba starts
    run_dir = str(c.run_dir)
    distributed.remove_stale_temporaries(run_dir)
    info = init_backend(cfg)
    scene = load_scene_from_config(cfg.scene)
    out = distributed.run_stage(
        scene, cfg, run_dir, scene_config=resolved_config(cfg.scene),
        extra_meta={"seed": int(cfg.seed), "backend": info.variant, "jax_backend": jax.default_backend(),
                    "versions": package_versions(), "config": resolved_config(cfg)})
    where = f"stage {out['stage']}, job {out['job']} of {out['jobs']}"
    if "data" in out:
        d = out["data"]
        print(f"{where}: data shards {len(d['made'])} made, {len(d['shards']) - len(d['made'])} found complete "
              f"({d['seconds']:.1f} s tracing)")
    if "frontier" in out:
        print(f"{where}: top stage done, {out['frontier']} subtree(s) for the subtree jobs")
    if "subtrees" in out:
        print(f"{where}: subtrees {out['subtrees']} fitted -> {run_dir}")
    if "metrics" in out:
        m = out["metrics"]
        write_atomic(f"{run_dir}/config.yaml", lambda tmp: OmegaConf.save(cfg, tmp, resolve=True))
        print(f"merged {m['cluster']['subtrees']} subtree(s): {m['num_partitions']} partitions, {m['num_params']} "
              f"parameters ({m['model_bytes'] / 1e6:.3f} MB); val relMSE {m['val_relmse_indirect']:.4f}, test relMSE "
              f"{m['test_relmse_indirect']:.4f} -> {run_dir}")
        if stop_summary(m):
            print(stop_summary(m))
    return out


@hydra.main(config_path="../configs", config_name="train_rrf_cluster", version_base=None)
@one_line_errors
def main(cfg) -> None:
    run_cluster_stage(cfg)


if __name__ == "__main__":
    entry(main, "train_rrf_cluster")
