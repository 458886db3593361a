"""End-to-end RRF training for a scene: data, attribute choice, adaptive fit, evaluation, model files.

``train_scene`` is what ``python -m experiments.train_rrf`` runs. The run directory receives
``model.npz`` (+ its JSON sidecar, via rrf.model.checkpoint), ``metrics.json`` and, while training,
``train_state.npz``: the model at the end of the last finished partition round, from which an
interrupted run resumes when started again with the same configuration.
"""
from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

import numpy as np

from frames.metrics import relmse
from frames.atomic import write_json_atomic

from rrf.model import checkpoint, ensemble, features, partition
from rrf.scene.training_data import (Dataset, coverage, dataset_root, generate_split, noise_variance, spec_from_config,
                                     spec_views)
from rrf.scene.load import LoadedScene

MODEL_FILE = "model.npz"
STATE_FILE = "train_state.npz"


def relmse_samples(pred: np.ndarray, ref: np.ndarray) -> float:
    """docs/design.md relMSE (``frames.metrics.relmse``) over samples (hit pixels) and channels."""
    return relmse(pred, ref)


def design_matrix(ds: Dataset, attributes) -> np.ndarray:
    return features.assemble(ds.arrays, attributes).astype(np.float32)


def choose_attributes(scene: LoadedScene, train: Dataset, override=None, to_light: bool = True):
    """The scene's input attributes: from the data and materials (with the derived ``to_light``
    wherever the light is an input, unless ``to_light`` is False), or the validated override."""
    return features.select_attributes(train.arrays, override, all_diffuse=scene.all_diffuse, to_light=to_light)


def _config_hash(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def fit_options(cfg) -> ensemble.FitConfig:
    """The fit configuration of ensemble.fit_rrf from the model/partition/train/backend config sections."""
    opt = str(getattr(cfg.train.optimizer, "value", cfg.train.optimizer))  # FitConfig checks it
    hidden = [list(cfg.model.hidden)] + [list(h) for h in (cfg.model.grow or [])]
    for h in hidden:
        if not h or any(int(u) < 1 for u in h):
            raise ValueError(f"model sizes must be lists of positive widths, got {h}")
    if not 0.0 < float(cfg.partition.error_threshold):
        raise ValueError(f"partition.error_threshold must be > 0, got {cfg.partition.error_threshold}")
    relative_floor = float(cfg.train.relative_floor)
    if not 0.0 <= relative_floor < float("inf"):
        raise ValueError(f"train.relative_floor must be >= 0 (0: plain MSE), got {cfg.train.relative_floor}")
    if not 0.0 <= float(cfg.partition.noise_factor):
        raise ValueError(f"partition.noise_factor must be >= 0 (0: off), got {cfg.partition.noise_factor}")
    return ensemble.FitConfig(
        hidden=tuple(tuple(int(u) for u in h) for h in hidden) if len(hidden) > 1 else tuple(int(u) for u in hidden[0]),
        optimizer=opt,
        error_threshold=float(cfg.partition.error_threshold),
        noise_factor=float(cfg.partition.noise_factor),
        min_samples=int(cfg.partition.min_samples),
        holdout_share=float(cfg.partition.get("holdout_share", 0.0)),
        noise_z=float(cfg.partition.get("noise_z", 0.0)),
        max_depth=_optional_int(cfg.partition, "max_depth", 0),
        max_leaves=_optional_int(cfg.partition, "max_leaves", 1),
        time_budget_s=_time_budget(cfg.partition),
        overlap=float(cfg.partition.overlap),
        split_rule=str(getattr(cfg.partition.split_rule, "value", cfg.partition.split_rule)),
        max_samples_per_leaf=int(cfg.train.max_samples_per_leaf),
        lm_iterations=int(cfg.train.iterations),
        adam_steps=int(cfg.train.iterations),
        adam_lr=float(cfg.train.learning_rate),
        relative_floor=relative_floor,
        relative_channels=bool(cfg.train.get("relative_channels", False)),
        seed=int(cfg.seed),
        devices=_devices(cfg.backend.get("devices", 0) if "backend" in cfg else 0),
        memory_bytes=_memory_bytes(cfg.backend.get("memory_gb") if "backend" in cfg else None),
    )


def _optional_int(section, name: str, least: int):
    """An explicit limit of the section (an int >= ``least``), or None (derived by the fit)."""
    v = section.get(name)
    if v is None:
        return None
    if int(v) != v or int(v) < least:
        raise ValueError(f"partition.{name} must be an integer >= {least} or null (derived), got {v}")
    return int(v)


def _time_budget(section):
    """partition.time_budget_s as seconds > 0, or None (no time limit)."""
    v = section.get("time_budget_s")
    if v is None:
        return None
    if not 0.0 < float(v) < float("inf"):
        raise ValueError(f"partition.time_budget_s must be > 0 seconds or null (no limit), got {v}")
    return float(v)


def _memory_bytes(gb):
    """backend.memory_gb as bytes, or None (the machine's available memory)."""
    if gb is None:
        return None
    if not 0.0 < float(gb) < float("inf"):
        raise ValueError(f"backend.memory_gb must be > 0 or null (the machine's), got {gb}")
    return int(float(gb) * 1e9)


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB"


def check_estimates(spec, fit_cfg: ensemble.FitConfig) -> dict:
    """Refuse a run whose estimated data or model exceeds the caps (ValueError, one line naming the
    estimate and the cap), before any data is made; else the estimates. The data: every pixel of
    every view a sample (an upper bound: background pixels hold none) at
    ``leaf_cap.data_bytes_per_sample`` of the widest input, within the memory the leaves leave; the
    model: ``max_leaves`` leaves (one where derived, the least a derived cap allows) of the largest
    network size at their padded samples (``leaf_cap.bytes_per_leaf``), within
    ``leaf_cap.MEMORY_FRACTION`` of it; the time: the first round (``leaf_cap.first_round_seconds``,
    a lower bound) within ``partition.time_budget_s``."""
    from rrf.model import mlp, train
    from rrf.model.ensemble import leaf_cap

    avail, source = leaf_cap.memory_of(fit_cfg)
    frac = leaf_cap.MEMORY_FRACTION
    of = f"of {_gb(avail)} ({source})"
    D = features.total_width(features.ATTRIBUTES)
    stored = sum(w for n, w in features.ATTRIBUTES if n not in features.DERIVED)
    per_split = {s: int(spec.lights[s]) * int(spec.cameras[s]) * int(spec.width) * int(spec.height)
                 for s in ("train", "val", "test")}
    samples = sum(per_split.values())
    data = samples * leaf_cap.data_bytes_per_sample(D, stored)
    if data > (1.0 - frac) * avail:
        raise ValueError(f"the training data is estimated at up to {_gb(data)} ({samples} samples: the views of "
                         f"every split x {spec.width}x{spec.height} px), over its cap {_gb((1 - frac) * avail)} "
                         f"({1 - frac:.0%} {of}): lower data.*_lights, data.*_cameras or data.width/height")
    hidden = max(fit_cfg.candidates(), key=lambda h: mlp.num_params(D, h))
    C = train.round_up(min(per_split["train"], fit_cfg.max_samples_per_leaf or per_split["train"]))
    leaves = int(fit_cfg.max_leaves or leaf_cap.MIN_CAP)
    model = leaves * leaf_cap.bytes_per_leaf(D, hidden, C, 0.0)["total"] + 8.0 * per_split["train"] * (1 + 2 * fit_cfg.overlap) ** 3
    if model > frac * avail:
        raise ValueError(f"the model's fit is estimated at {_gb(model)} ({leaves} leaves of {C} samples, network "
                         f"{list(hidden)}), over its cap {_gb(frac * avail)} ({frac:.0%} {of}): lower "
                         "partition.max_leaves or train.max_samples_per_leaf")
    steps = fit_cfg.adam_steps if fit_cfg.optimizer == "adam" else fit_cfg.lm_iterations
    first = leaf_cap.first_round_seconds(fit_cfg.optimizer, D, hidden, C, steps)
    budget = fit_cfg.time_budget_s
    if budget is not None and first > budget:
        raise ValueError(f"the fit's first round is estimated at {first:.3g} s at least ({steps} {fit_cfg.optimizer} "
                         f"steps on {C} samples), over the time cap partition.time_budget_s={budget:g} s")
    return {"data_bytes": int(data), "model_bytes": int(model), "first_round_s": first, "memory_bytes": int(avail),
            "memory_source": source}


def _devices(n):
    """fit_rrf's ``devices`` from backend.devices: 0 -> None (unsharded), -1 -> all devices, n -> n."""
    n = int(n)
    if n == 0:
        return None
    if n < -1:
        raise ValueError(f"backend.devices must be 0 (unsharded), -1 (all) or a device count, got {n}")
    import jax

    return jax.device_count() if n == -1 else n


STOP_WORDS = {"error_threshold": "met the error threshold", "noise": "within their noise floor",
              "max_depth": "stopped at partition.max_depth", "max_leaves": "stopped at partition.max_leaves",
              "min_samples": "stopped by partition.min_samples", "time_budget": "stopped by partition.time_budget_s",
              "unjudged": "unjudged (too few validation and held-out samples)", "unsplit": "unsplit"}


def stop_summary(metrics: dict) -> str:
    """One line: why the fit's leaves stopped splitting (metrics["leaves_stopped_by"]), naming the
    tree limits that stopped leaves still above the threshold and their noise floor; "" for a run
    trained before the count was recorded."""
    by = metrics.get("leaves_stopped_by") or {}
    if not by:
        return ""
    limits = (metrics.get("fit_report") or {}).get("limits") or {}

    def words(r):
        lim = limits.get(r) if r in ("max_leaves", "max_depth") else None
        return STOP_WORDS.get(r, r) + (f" {lim['value']} ({lim['source']})" if lim else "")

    parts = [f"{n} {words(r)}" for r, n in by.items() if n]
    limited = sum(n for r, n in by.items() if r not in ("error_threshold", "noise"))
    line = "leaves: " + ", ".join(parts)
    if limited:
        line += f" ({limited} still above both: a tree limit, not the error, ended the fit there)"
    return line


def train_scene(scene: LoadedScene, cfg, run_dir: str | os.PathLike, scene_config: dict | None = None,
                extra_meta: dict | None = None) -> dict:
    """Generate (or reuse) the data, fit the RRF, evaluate it and write the run directory.

    ``scene_config`` (name, path, boxes) is stored with the model so a renderer can reload the
    scene. Returns the metrics dict (also written to ``run_dir/metrics.json``).
    """
    run_dir = Path(run_dir)
    spec = spec_from_config(cfg.data, int(cfg.seed), (cfg.get("scene") or {}).get("fov_range"))
    fit_cfg = fit_options(cfg)
    check_estimates(spec, fit_cfg)  # refused before any data, model or run file is made
    growth_options(cfg.partition)
    run_dir.mkdir(parents=True, exist_ok=True)
    _remove_stale_temporaries(run_dir)
    if cfg.model.attributes is not None:  # a bad override fails now, not after the data is made
        features.select_attributes({n: np.zeros((0, w), np.float32) for n, w in features.ATTRIBUTES},
                                   cfg.model.attributes)
    t0 = time.perf_counter()
    # the noise rule needs a second, independent trace of the validation targets (one more val split)
    noise = fit_cfg.noise_factor > 0
    splits = {s: generate_split(scene, spec, s, cfg.data.cache_dir, noise=noise and s == "val")
              for s in ("train", "val", "test")}
    datagen_wall = time.perf_counter() - t0
    for s, ds in splits.items():
        if ds.size == 0:
            raise ValueError(f"the {s} views see no surface: check scene.camera_box and scene.target_box")
    attributes = choose_attributes(scene, splits["train"], cfg.model.attributes, bool(cfg.model.to_light))
    X = {s: design_matrix(ds, attributes) for s, ds in splits.items()}

    state_key = _config_hash({"scene": scene.fingerprint, "data": spec.__dict__, "fit": fit_cfg.fit_key(),
                              "attrs": attributes})
    state_path = run_dir / STATE_FILE
    init_model = _resume_model(state_path, scene, state_key) if bool(cfg.resume) else None

    def on_round(model, info):
        checkpoint.save_checkpoint(state_path, model, scene_name=scene.name, scene_fingerprint=scene.fingerprint,
                                   extra={"state_key": state_key, "round": _jsonable(info)})

    t1 = time.perf_counter()
    model, report = ensemble.fit_rrf(
        X["train"], splits["train"].target, X["val"], splits["val"].target, attributes,
        fit_cfg, init_model=init_model, on_round=on_round, return_report=True,
        val_noise_var=noise_variance(splits["val"].target, splits["val"].target_b) if noise else None,
    )
    # the resumed fits of the added views write no state: an interrupted run resumes the first fit and
    # replays the rounds, their views read from the data cache
    model, report, splits["train"], X["train"] = _fed_starving_leaves(
        scene, cfg, spec, fit_cfg, model, report, splits, X, attributes,
        lambda m, cfg_fit, X_train, Y_train: ensemble.fit_rrf(
            X_train, Y_train, X["val"], splits["val"].target, attributes, cfg_fit, init_model=m, on_round=None,
            return_report=True, val_noise_var=noise_variance(splits["val"].target, splits["val"].target_b) if noise else None),
        time.perf_counter() - t1)
    traced = added_trace_seconds(report)
    seconds = {"datagen_wall": datagen_wall + traced, "train": time.perf_counter() - t1 - traced}
    metrics = run_metrics(scene, model, report, fit_cfg, spec, splits, attributes, X, seconds, init_model is not None)
    if extra_meta:
        metrics.update(extra_meta)
    checkpoint.save_checkpoint(
        run_dir / MODEL_FILE, model, scene_name=scene.name, scene_fingerprint=scene.fingerprint,
        extra={"scene": scene.name, "scene_config": scene_config or {"name": scene.name}, "scene_info": scene_meta(scene), "metrics": {k: metrics[k] for k in ("attributes", "num_partitions", "num_params", "model_bytes")}},
    )
    write_json_atomic(run_dir / "metrics.json", metrics)
    if state_path.exists():
        state_path.unlink()
    return metrics


def growth_options(section) -> tuple[int, bool]:
    """(partition.starving_views, partition.grow_data), validated: one of them at most."""
    per_leaf = int(section.get("starving_views", 0) or 0)
    grow = bool(section.get("grow_data", False))
    if per_leaf < 0:
        raise ValueError(f"partition.starving_views must be >= 0 (0: off), got {per_leaf}")
    if grow and per_leaf:
        raise ValueError("partition.grow_data sizes the views to the leaves itself: set partition.starving_views=0 with it")
    return per_leaf, grow


def _fed_starving_leaves(scene, cfg, spec, fit_cfg, model, report, splits, X, attributes, refit, fit_s: float):
    """Training views aimed at the starving leaves (``rrf.realtime.data_growth``): rounds sized to
    the leaves' deficits with ``partition.grow_data``, or one round of ``partition.starving_views``
    views per leaf. (model, report, training split, its design matrix); unchanged when both are off
    or no leaf starves. The report records it: ``data_growth`` (every round and why they stopped),
    ``views_added`` (the round of starving_views)."""
    from rrf.realtime import data_growth

    per_leaf, grow = growth_options(cfg.partition)
    if not (grow or (per_leaf and (report.get("starving") or {}).get("count"))):
        return model, report, splits["train"], X["train"]  # with grow_data the record says why nothing was added

    def data_fits(grown) -> bool:
        try:
            check_estimates(grown, fit_cfg)
            return True
        except ValueError:
            return False

    run = data_growth.GrowthRun(scene, spec, fit_cfg, int(cfg.seed),
                                dataset_root(scene, spec, cfg.data.cache_dir) / data_growth.CACHE_FOLDER,
                                lambda ds: design_matrix(ds, attributes), refit, data_fits)
    model2, report2, train, X_train, record = data_growth.grow(run, model, report, splits["train"], X["train"], fit_s,
                                                               per_leaf or None, data_growth.MAX_ROUNDS if grow else 1)
    if grow:
        report2["data_growth"] = record
    elif record["rounds"]:
        report2["views_added"] = {"per_leaf": per_leaf, **record["rounds"][0]}
    else:
        report2["views_added"] = {"per_leaf": per_leaf, "views": 0, "reason": f"no added view fits the {record['stopped']}"}
    return model2, report2, train, X_train


def added_trace_seconds(report: dict) -> float:
    """Seconds this run spent tracing views added to the training split (counted as data time)."""
    rounds = list((report.get("data_growth") or {}).get("rounds") or []) + [report.get("views_added") or {}]
    return float(sum(r.get("traced_s", 0.0) for r in rounds))


def _remove_stale_temporaries(run_dir: Path) -> None:
    """Delete the temporary files of a run killed while writing its state, model or metrics."""
    for name in (STATE_FILE, MODEL_FILE, "metrics.json"):
        for stale in run_dir.glob(f".{name}.*.tmp"):
            stale.unlink(missing_ok=True)


def _resume_model(state_path: Path, scene: LoadedScene, state_key: str):
    """The model of an interrupted run's state file, when it exists, loads and was made with the same
    configuration (``state_key``); else None (train from scratch)."""
    if not state_path.exists():
        return None
    try:
        ck = checkpoint.load_checkpoint(state_path, expected_fingerprint=scene.fingerprint)
    except ValueError:
        return None
    if (ck.meta.get("extra") or {}).get("state_key") != state_key:
        return None
    return ck.model


def run_metrics(scene: LoadedScene, model, report: dict, fit_cfg, spec, splits: dict, attributes, X: dict,
                 seconds: dict, resumed: bool) -> dict:
    """metrics.json of a finished fit: the model's size, its relMSE on the val and test samples, the
    fit's report, the data's sizes and coverage; ``seconds``: datagen_wall and train wall-clock."""
    pred = {s: np.asarray(ensemble.predict_grouped(model, X[s])) for s in ("val", "test")}
    metrics = {
        "scene": scene.name,
        "attributes": [n for n, _ in attributes],
        "num_partitions": int(model.num_leaves),
        "num_params": int(model.num_params),
        "model_bytes": int(model.model_bytes),
        "hidden": list(model.hidden),
        "optimizer": fit_cfg.optimizer,
        "datagen_s": float(sum(ds.seconds for ds in splits.values())),
        "datagen_wall_s": float(seconds["datagen_wall"]),
        "train_s": float(seconds["train"]),
        "val_relmse_indirect": relmse_samples(pred["val"], splits["val"].target),
        "test_relmse_indirect": relmse_samples(pred["test"], splits["test"].target),
        "val_rel_l2": float(report.get("val_rel_l2", float("nan"))),
        "noise_factor": fit_cfg.noise_factor,
        "leaves_within_noise": int(report.get("leaves_within_noise", 0)),
        # why each leaf stopped splitting (rrf.model.ensemble.STOP_REASONS): a tree limit that stopped
        # leaves still above the error threshold and their noise floor is a budget the scene outgrew
        "leaves_stopped_by": dict(report.get("leaves_stopped_by", {})),
        "samples": {s: int(ds.size) for s, ds in splits.items()},
        "views": {s: int(spec.lights[s] * spec.cameras[s]) + (added_views(report) if s == "train" else 0)
                  for s in splits},
        # distinct lights, cameras and fovs of each split beside its sample count (data.layout)
        "coverage": {s: {"layout": spec.layout, **coverage(spec_views(scene, spec, s), ds.size)}
                     for s, ds in splits.items()},
        "spp": spec.spp,
        "resumed": resumed,
        "fit_report": _jsonable(report),
    }
    metrics["fit_report"]["coverage"] = metrics["coverage"]["train"]
    if "starving" in report:
        metrics["fit_report"]["starving"] = starving_views(model, report["starving"], X["train"],
                                                           splits["train"].view_id)
    return metrics


def starving_views(model, starving: dict, X_train: np.ndarray, view_id: np.ndarray, top: int = 8) -> dict:
    """The fit's starving leaves (above the error target, too few samples to split) with the training
    views that feed them: per leaf the ``top`` views with the most samples in it, and every such view
    (``views``, ascending). ``partition.starving_views`` adds views aimed at them (``rrf.realtime.starving``)."""
    out = dict(starving)
    ids = np.asarray(starving.get("leaf_ids") or [], np.int64)
    leaf = np.asarray(partition.lookup(model.tree, X_train[:, :3])) if len(ids) else np.zeros(0, np.int64)
    per_leaf = []
    for l in ids:
        v, n = np.unique(np.asarray(view_id)[leaf == l], return_counts=True)
        order = np.argsort(-n, kind="stable")[:top]
        per_leaf.append({"leaf": int(l), "views": v[order].tolist(), "samples": n[order].tolist()})
    out["feeding_views"] = per_leaf
    out["views"] = sorted({int(v) for p in per_leaf for v in p["views"]})
    return out


def added_views(report: dict) -> int:
    """Views added to the training split by the starving leaves' rounds (``data_growth``)."""
    return int((report.get("data_growth") or {}).get("views", 0) + (report.get("views_added") or {}).get("views", 0))


def scene_meta(scene: LoadedScene) -> dict:
    """What a run records of its scene (metrics.json ``scene_info``)."""
    return {
        "name": scene.name,
        "fingerprint": scene.fingerprint,
        "light_box": scene.light_box.tolist(),
        "camera_box": scene.camera_box.tolist(),
        "target_box": scene.target_box.tolist(),
        "light_intensity": np.asarray(scene.light_intensity).tolist(),
    }


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist() if obj.size <= 4096 else f"array{obj.shape}"
    if isinstance(obj, (np.generic,)):
        return obj.item()
    if isinstance(obj, (int, float, str, bool)) or obj is None:
        return obj
    return str(obj)
