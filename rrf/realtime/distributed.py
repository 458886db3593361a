"""One scene's training spread over the jobs of an array (``python -m experiments.train_rrf_cluster``).

Stages, each a job array or one process, all reading and writing one shared run directory:
- ``data`` (array): job j of J makes every J-th shard of the dataset (the train, val and test shards
  in one list, a val shard with its second estimate) into the dataset's cache folder. Shard files are
  written atomically and a complete one is never remade, so a job that dies is simply run again, and
  the dataset (the shards concatenated in order) is the one process's bit for bit: a view is traced
  with its own seed (``rrf.scene.training_data``), whichever job traces it.
- ``top`` (one process): the adaptive fit's top levels (``rrf.model.ensemble.subtrees.fit_top``),
  written to ``split_fit/top.pkl``.
- ``subtrees`` (array): job j fits every J-th subtree into ``split_fit/subtree_<k>.pkl``.
- ``merge`` (one process): the model and the run record of ``train_rrf`` (``model.npz``,
  ``metrics.json``) from the top stage and every subtree.
- ``all``: the four in one process, in order (the one-process reference).

Every stage file carries the key of the data, fit settings and attributes it was made for (a subtree's
also the id of the top stage it grew from); a stage skips its finished files (``resume=true``) and a later stage refuses to start while a file it reads is
missing, naming it.
"""
from __future__ import annotations

import hashlib
import json
import pickle
import time
import uuid
from pathlib import Path

import numpy as np

from frames.atomic import write_atomic, write_json_atomic

from rrf.model import checkpoint
from rrf.model.ensemble import subtrees
from rrf.realtime.training import (MODEL_FILE, run_metrics, scene_meta, check_estimates, choose_attributes,
                                   design_matrix, fit_options)
from rrf.scene import training_data as td
from rrf.scene.load import LoadedScene

STAGES = ("all", "data", "top", "subtrees", "merge")
FIT_DIR = "split_fit"


def data_units(scene: LoadedScene, spec: td.DataSpec) -> list[tuple[str, int]]:
    """Every shard of the dataset as (split, shard index), train first: the items the data jobs share."""
    return [(s, k) for s in td.SPLITS for k in range(len(td.split_shards(td.spec_views(scene, spec, s), spec)))]


def make_data_share(scene: LoadedScene, spec: td.DataSpec, cache_dir, job: int, jobs: int, noise: bool,
                    progress: bool = True) -> dict:
    """Make (or find complete) the shards of job ``job`` of ``jobs`` (``subtrees.job_share`` of
    :func:`data_units`); ``noise``: the val shards with their second estimate. Returns the shards
    made and found and the seconds spent tracing."""
    from report.progress import progress as progress_bar

    units = data_units(scene, spec)
    mine = [units[i] for i in subtrees.job_share(len(units), jobs, job)]
    root = td.dataset_root(scene, spec, cache_dir)
    views = {s: td.split_shards(td.spec_views(scene, spec, s), spec) for s in td.SPLITS}
    bar = progress_bar(sum(len(views[s][k]) for s, k in mine), f"data job {job}/{jobs}", "view", progress)
    made, seconds = [], 0.0
    for split, k in mine:
        chunk = views[split][k]
        shard, t = td.load_or_make_shard(scene, spec, split, k, chunk, root, bar)
        if noise and split == "val":
            _, t2 = td.load_or_make_noise_shard(scene, spec, split, k, chunk, shard, root, _Quiet())
            t += t2
        if t > 0:
            made.append(f"{split} {k}")
        seconds += t
    bar.close()
    return {"shards": [f"{s} {k}" for s, k in mine], "made": made, "seconds": seconds}


class _Quiet:
    """A progress bar that shows nothing (the second estimates count in the shard's view)."""

    def update(self, n=1):
        pass


def missing_shards(scene: LoadedScene, spec: td.DataSpec, cache_dir, noise: bool) -> list[str]:
    """The shards (``"val 3"``, ``"val 3 (2nd estimate)"``) whose complete file is not in the cache."""
    root = Path(cache_dir) / td.dataset_key(scene, spec)
    out = []
    for split, k in data_units(scene, spec):
        if not _loads(td.shard_path(root, split, k)):
            out.append(f"{split} {k}")
        if noise and split == "val" and not _loads(td.shard_path(root, split, k, noise=True)):
            out.append(f"{split} {k} (2nd estimate)")
    return out


def _loads(path: Path) -> bool:
    try:
        with np.load(path) as z:
            z.files  # noqa: B018  (a damaged file fails here)
        return True
    except Exception:
        return False


class SplitData:
    """The finished dataset of a run, assembled as the fit reads it (every shard must be in the cache)."""

    def __init__(self, scene: LoadedScene, cfg):
        self.spec = td.spec_from_config(cfg.data, int(cfg.seed), (cfg.get("scene") or {}).get("fov_range"))
        self.fit_cfg = fit_options(cfg)
        self.noise = self.fit_cfg.noise_factor > 0
        missing = missing_shards(scene, self.spec, cfg.data.cache_dir, self.noise)
        if missing:
            shown = ", ".join(missing[:6]) + (f" and {len(missing) - 6} more" if len(missing) > 6 else "")
            raise ValueError(f"{len(missing)} data shard(s) missing ({shown}): run cluster.stage=data for every job first")
        self.splits = {s: td.generate_split(scene, self.spec, s, cfg.data.cache_dir, progress=False,
                                            noise=self.noise and s == "val") for s in td.SPLITS}
        for s, ds in self.splits.items():
            if ds.size == 0:
                raise ValueError(f"the {s} views see no surface: check scene.camera_box and scene.target_box")
        self.attributes = choose_attributes(scene, self.splits["train"], cfg.model.attributes, bool(cfg.model.to_light))
        self.X = {s: design_matrix(ds, self.attributes) for s, ds in self.splits.items()}
        val = self.splits["val"]
        self.val_var = td.noise_variance(val.target, val.target_b) if self.noise else None
        self.top_depth = int(cfg.cluster.top_depth)
        self.key = hashlib.sha256(json.dumps(
            {"data": td.dataset_key(scene, self.spec), "fit": self.fit_cfg.fit_key(), "attrs": self.attributes,
             "top_depth": self.top_depth}, sort_keys=True, default=str).encode()).hexdigest()[:16]

    def fit_args(self):
        """(X, Y, Xv, Yv) of the fit."""
        return self.X["train"], self.splits["train"].target, self.X["val"], self.splits["val"].target


def _save(path: Path, obj: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)

    def _write(tmp):
        with open(tmp, "wb") as fh:
            pickle.dump(obj, fh, protocol=pickle.HIGHEST_PROTOCOL)

    write_atomic(path, _write, suffix=".tmp")


def _load(path: Path, key: str, top_id: str | None = None) -> dict | None:
    """A stage file made for ``key`` (and, for a subtree, from the top stage ``top_id``), or None
    (absent, damaged, or made for other data, settings or another top stage)."""
    try:
        with open(path, "rb") as fh:
            obj = pickle.load(fh)
    except Exception:
        return None
    if not isinstance(obj, dict) or obj.get("key") != key:
        return None
    return obj if top_id is None or obj.get("top_id") == top_id else None


def subtree_path(run_dir: Path, k: int) -> Path:
    return Path(run_dir) / FIT_DIR / f"subtree_{k:04d}.pkl"


def run_top(data: SplitData, run_dir: Path, resume: bool = True) -> dict:
    """The top stage (loaded when finished for the same key); its state."""
    path = Path(run_dir) / FIT_DIR / "top.pkl"
    top = _load(path, data.key) if resume else None
    if top is None:
        t0 = time.perf_counter()
        top = subtrees.fit_top(*data.fit_args(), data.attributes, data.fit_cfg, data.top_depth, data.val_var)
        top.update(key=data.key, seconds=time.perf_counter() - t0, top_id=uuid.uuid4().hex)
        _save(path, top)
    return top


def _top_of(data: SplitData, run_dir: Path) -> dict:
    top = _load(Path(run_dir) / FIT_DIR / "top.pkl", data.key)
    if top is None:
        raise ValueError(f"no top stage for these data and settings in {Path(run_dir) / FIT_DIR}: "
                         "run cluster.stage=top first")
    return top


def run_subtrees(data: SplitData, run_dir: Path, job: int, jobs: int, resume: bool = True) -> list[int]:
    """Fit job ``job``'s subtrees (those not finished for the same key); their indices."""
    top = _top_of(data, run_dir)
    X, Y, Xv, Yv = data.fit_args()
    mine = subtrees.job_share(len(top["frontier"]), jobs, job)
    for k in mine:
        if resume and _load(subtree_path(run_dir, k), data.key, top["top_id"]) is not None:
            continue
        t0 = time.perf_counter()
        sub = subtrees.fit_subtree(X, Y, Xv, Yv, top, k, data.fit_cfg, data.val_var)
        sub.update(key=data.key, seconds=time.perf_counter() - t0, job=job, jobs=jobs, top_id=top["top_id"])
        _save(subtree_path(run_dir, k), sub)
    return mine


def run_merge(scene: LoadedScene, data: SplitData, run_dir: Path, scene_config: dict | None = None,
              extra_meta: dict | None = None) -> dict:
    """Merge the top stage and every subtree into ``run_dir/model.npz`` and ``metrics.json`` (the keys of
    ``train_rrf``'s, plus ``cluster``); the metrics."""
    run_dir = Path(run_dir)
    top = _top_of(data, run_dir)
    subs = [_load(subtree_path(run_dir, k), data.key, top["top_id"]) for k in range(len(top["frontier"]))]
    missing = [k for k, s in enumerate(subs) if s is None]
    if missing:
        raise ValueError(f"{len(missing)} of {len(subs)} subtree(s) missing ({', '.join(map(str, missing[:8]))}): "
                         "run cluster.stage=subtrees for every job first")
    model, report = subtrees.merge_subtrees(top, subs, data.fit_cfg, data.X["val"], data.splits["val"].target)
    fit_s = top["seconds"] + sum(s["seconds"] for s in subs)
    # the jobs' wall clocks do not add up: the data's is the shards' summed tracing time
    seconds = {"datagen_wall": sum(ds.seconds for ds in data.splits.values()), "train": fit_s}
    metrics = run_metrics(scene, model, report, data.fit_cfg, data.spec, data.splits, data.attributes, data.X,
                           seconds, False)
    metrics["cluster"] = {
        "top_depth": data.top_depth, "subtrees": len(subs), "top_s": top["seconds"],
        "subtree": [{"index": s["index"], "job": s["job"], "jobs": s["jobs"], "leaves": s["tree"].num_leaves,
                     "seconds": s["seconds"]} for s in subs],
    }
    metrics.update(extra_meta or {})
    checkpoint.save_checkpoint(
        run_dir / MODEL_FILE, model, scene_name=scene.name, scene_fingerprint=scene.fingerprint,
        extra={"scene": scene.name, "scene_config": scene_config or {"name": scene.name},
               "scene_info": scene_meta(scene),
               "metrics": {k: metrics[k] for k in ("attributes", "num_partitions", "num_params", "model_bytes")}})
    write_json_atomic(run_dir / "metrics.json", metrics)
    return metrics


def check_job(stage: str, job: int, jobs: int) -> None:
    """A known stage and a job index inside its array."""
    if stage not in STAGES:
        raise ValueError(f"cluster.stage must be one of {', '.join(STAGES)}, got {stage!r}")
    subtrees.job_share(0, int(jobs), int(job))


def check_one_process_only(partition) -> None:
    """ValueError (one line) for partition settings the split fit does not run: views added to
    starving leaves (``grow_data``, ``starving_views``) trace data between fit rounds, and the
    hold-out (``holdout_share``) is drawn over the whole fit's samples, which no subtree job holds."""
    used = [f"partition.{k}={partition.get(k)}" for k, off in (("grow_data", False), ("starving_views", 0),
                                                                ("holdout_share", 0.0)) if (partition.get(k) or off) != off]
    if used:
        raise ValueError(f"{', '.join(used)}: train_rrf_cluster does not run this (one process only: use train_rrf)")


def run_stage(scene: LoadedScene, cfg, run_dir, scene_config=None, extra_meta=None) -> dict:
    """Run ``cfg.cluster.stage`` for job ``cfg.cluster.job`` of ``cfg.cluster.jobs``; a summary dict
    (the metrics for ``merge`` and ``all``)."""
    c = cfg.cluster
    stage, job, jobs = str(c.stage), int(c.job), int(c.jobs)
    check_job(stage, job, jobs)
    if int(c.top_depth) < 0:
        raise ValueError(f"cluster.top_depth must be >= 0, got {c.top_depth}")
    subtrees._one_size(fit_options(cfg))  # model.grow is refused before any data is traced
    check_one_process_only(cfg.partition)  # and so are the rules only one process runs
    check_estimates(td.spec_from_config(cfg.data, int(cfg.seed), (cfg.get("scene") or {}).get("fov_range")),
                    fit_options(cfg))  # so are data and models over the caps
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    out: dict = {"stage": stage, "job": job, "jobs": jobs}
    if stage in ("data", "all"):
        spec = td.spec_from_config(cfg.data, int(cfg.seed), (cfg.get("scene") or {}).get("fov_range"))
        noise = fit_options(cfg).noise_factor > 0
        j, n = (0, 1) if stage == "all" else (job, jobs)
        out["data"] = make_data_share(scene, spec, cfg.data.cache_dir, j, n, noise, bool(cfg.get("progress", True)))
    if stage == "data":
        return out
    data = SplitData(scene, cfg)
    resume = bool(cfg.resume)
    if stage in ("top", "all"):
        top = run_top(data, run_dir, resume)
        out["frontier"] = len(top["frontier"])
    if stage in ("subtrees", "all"):
        j, n = (0, 1) if stage == "all" else (job, jobs)
        out["subtrees"] = run_subtrees(data, run_dir, j, n, resume)
    if stage in ("merge", "all"):
        out["metrics"] = run_merge(scene, data, run_dir, scene_config, extra_meta)
    return out


def remove_stale_temporaries(run_dir) -> None:
    """Delete temporary files left by a job killed while writing a stage file."""
    d = Path(run_dir) / FIT_DIR
    if d.is_dir():
        for stale in d.glob(".*.tmp"):
            stale.unlink(missing_ok=True)

