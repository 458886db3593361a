"""Save and load an RRFModel with metadata and optional optimiser state (one .npz file).

Layout: arrays ``tree/<field>``, ``params/<layer>/W|b``, ``norm/<field>``, ``state/<i>`` (leaves of
an AdamState / LMState, flattened in pytree order with every network-parameter subtree written as
its layers' ``(W, b)`` tuple, the layout from before the Flax module, so files load both ways) and
``__meta__`` (a JSON string as uint8):
format, version, attributes, hidden, clip, tree depth, scene name and fingerprint, config,
counters (training steps / iterations / round) and the kind of train state. Writes go to a temporary
file in the target directory, then ``os.replace`` (atomic). Every load problem is a ValueError with
a one-line message.
"""
from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from frames.atomic import write_atomic

from rrf.model import features, mlp, partition, train
from rrf.model.ensemble.model import RRFModel

FORMAT = "rrf-checkpoint"
VERSION = 1
_TREE_FIELDS = ("lo", "hi", "axis", "split", "left", "right", "leaf", "node_depth", "leaf_node")
_NORM_FIELDS = ("in_center", "in_scale", "out_mean", "out_scale")
LEGACY_OVERLAP = 0.1  # training overlap assumed for files without one (every earlier run's default)


class Checkpoint(NamedTuple):
    model: RRFModel
    meta: dict  # scene_name, scene_fingerprint, config, counters, extra, ...
    train_state: Any  # train.AdamState | train.LMState | None


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    return x


def save_checkpoint(path, model: RRFModel, *, scene_name: str = "", scene_fingerprint: str = "",
                    config: dict | None = None, counters: dict | None = None, train_state=None,
                    extra: dict | None = None) -> Path:
    """Write ``path`` atomically; returns it. train_state: AdamState, LMState or None."""
    path = Path(path)
    arrays = {}
    for f in _TREE_FIELDS:
        arrays[f"tree/{f}"] = np.asarray(getattr(model.tree, f))
    for i, (W, b) in enumerate(mlp.layers(model.params)):
        arrays[f"params/{i}/W"] = np.asarray(W, np.float32)
        arrays[f"params/{i}/b"] = np.asarray(b, np.float32)
    for f in _NORM_FIELDS:
        arrays[f"norm/{f}"] = np.asarray(getattr(model, f), np.float32)
    kind, n_state = None, 0
    if train_state is not None:
        if isinstance(train_state, train.AdamState):
            kind = "adam"
        elif isinstance(train_state, train.LMState):
            kind = "lm"
        else:
            raise TypeError(f"unsupported train_state type {type(train_state).__name__}")
        for i, a in enumerate(_file_order(train_state)):
            arrays[f"state/{i:04d}"] = np.asarray(a)
        n_state = int(np.shape(jax.tree_util.tree_leaves(train_state.params)[0])[0])
    meta = {
        "format": FORMAT, "version": VERSION,
        "attributes": [[n, w] for n, w in model.attributes], "hidden": list(model.hidden),
        "clip": float(model.clip), "overlap": float(model.overlap), "tree_depth": int(model.tree.depth),
        "scene_name": str(scene_name), "scene_fingerprint": str(scene_fingerprint),
        "config": _jsonable(config or {}), "counters": _jsonable(counters or {}),
        "train_state": {"kind": kind, "num_leaves": n_state}, "extra": _jsonable(extra or {}),
    }
    arrays["__meta__"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)

    def _write(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())

    write_atomic(path, _write)
    return path


def _file_order(tree) -> list:
    """Leaves of a train state in the file's order: each Flax parameter subtree as mlp.layers."""
    as_layers = jax.tree_util.tree_map(lambda t: mlp.layers(t) if mlp.is_variables(t) else t, tree,
                                       is_leaf=mlp.is_variables)
    return jax.tree_util.tree_leaves(as_layers)


def _state_template(kind: str, params_template):
    if kind == "adam":
        return train.adam_init(params_template)
    if kind == "lm":
        return train.lm_init(params_template)
    raise ValueError(f"unknown train state kind '{kind}'")


def load_checkpoint(path, expected_fingerprint: str | None = None) -> Checkpoint:
    """Read a checkpoint; ``expected_fingerprint`` (if given) must equal the stored one."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(arrays.pop("__meta__").tobytes().decode())
        if meta.get("format") != FORMAT:
            raise ValueError(f"not an RRF checkpoint (format {meta.get('format')!r})")
        if int(meta.get("version", -1)) > VERSION:
            raise ValueError(f"checkpoint version {meta['version']} is newer than supported {VERSION}")
    except FileNotFoundError:
        raise ValueError(f"RRF checkpoint not found: {path}") from None
    except (OSError, zipfile.BadZipFile, KeyError, json.JSONDecodeError, UnicodeDecodeError, EOFError,
            ValueError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise ValueError(f"corrupt RRF checkpoint {path}: {msg}") from None
    if expected_fingerprint is not None and meta.get("scene_fingerprint") != expected_fingerprint:
        raise ValueError(f"RRF checkpoint {path} is for scene fingerprint {meta.get('scene_fingerprint')!r}, "
                         f"expected {expected_fingerprint!r}")
    try:
        attributes = features.as_attributes([tuple(a) for a in meta["attributes"]])
        hidden = tuple(int(h) for h in meta["hidden"])
        tree = partition.KDTree(**{f: arrays[f"tree/{f}"] for f in _TREE_FIELDS}, depth=int(meta["tree_depth"]))
        n_layers = len(hidden) + 1
        params = mlp.from_layers([(arrays[f"params/{i}/W"], arrays[f"params/{i}/b"]) for i in range(n_layers)])
        norm = {f: arrays[f"norm/{f}"] for f in _NORM_FIELDS}
        # files written before the model carried its training overlap: 0.1, FitConfig's default
        model = RRFModel(tree, params, **norm, attributes=attributes, hidden=hidden, clip=float(meta["clip"]),
                         overlap=float(meta.get("overlap", LEGACY_OVERLAP)))
        _check_model(model)
        state = None
        ts = meta.get("train_state") or {}
        if ts.get("kind"):
            n = int(ts["num_leaves"])
            tmpl_params = mlp.init_stacked(jax.random.split(jax.random.PRNGKey(0), n), model.in_dim, hidden)
            tmpl = _state_template(ts["kind"], tmpl_params)
            leaves, treedef = jax.tree_util.tree_flatten(tmpl)
            # position in the file of each template leaf
            order = _file_order(jax.tree_util.tree_unflatten(treedef, range(len(leaves))))
            keys = sorted(k for k in arrays if k.startswith("state/"))
            if len(keys) != len(leaves):
                raise ValueError(f"train state has {len(keys)} arrays, expected {len(leaves)}")
            loaded = [None] * len(leaves)
            for k, j in zip(keys, order):
                a, t = arrays[k], leaves[j]
                if a.shape != np.shape(t) or a.dtype != np.asarray(t).dtype:
                    raise ValueError(f"train state array {k} has shape {a.shape} {a.dtype}, "
                                     f"expected {np.shape(t)} {np.asarray(t).dtype}")
                loaded[j] = jnp.asarray(a)
            state = jax.tree_util.tree_unflatten(treedef, loaded)
    except (KeyError, TypeError, ValueError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise ValueError(f"corrupt RRF checkpoint {path}: {msg}") from None
    return Checkpoint(model, meta, state)


def _check_model(m: RRFModel) -> None:
    L, D = m.num_leaves, m.in_dim
    sizes = mlp.layer_sizes(D, m.hidden)
    if not mlp.is_variables(m.params) or mlp.num_layers(m.params) != len(sizes) - 1:
        raise ValueError(f"parameters are not a {len(sizes) - 1}-layer MLP")
    for i, ((W, b), a, c) in enumerate(zip(mlp.layers(m.params), sizes[:-1], sizes[1:])):
        if W.shape != (L, a, c) or b.shape != (L, c):
            raise ValueError(f"layer {i} has shapes {W.shape}, {b.shape}, expected {(L, a, c)}, {(L, c)}")
    for f, shp in (("in_center", (L, D)), ("in_scale", (L, D)), ("out_mean", (L, 3)), ("out_scale", (L,))):
        if np.shape(getattr(m, f)) != shp:
            raise ValueError(f"{f} has shape {np.shape(getattr(m, f))}, expected {shp}")
    if m.tree.num_leaves != L:
        raise ValueError(f"tree has {m.tree.num_leaves} leaves, parameters {L}")
    arrays = [a for W, b in mlp.layers(m.params) for a in (W, b)] + [getattr(m, f) for f in _NORM_FIELDS]
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise ValueError("non-finite parameters or normalisation")
