"""Training views added where leaves starve, then one more fit from the model.

A starving leaf is above the error target but cannot split: a child would hold fewer than
``partition.min_samples`` training samples (``fit_report.starving``). With
``partition.starving_views = k > 0``, ``rrf.realtime.training.train_scene`` adds k views per
starving leaf, each aimed at the child that would hold fewer samples (:func:`starved_children`;
:func:`aimed_views`: the camera's origin uniform in the scene's camera box, its target uniform in
the middle half of that box, the light uniform in the light box, the fov in the data's range; a
stream of its own), traces them like training views
(:func:`views_dataset`), appends them to the training split and resumes the fit from the model: the
leaves it kept stay, the failing ones split where the new samples let them. The added views are
bounded by the caps (``rrf.realtime.training.check_estimates``: fewer views where all of them would
not fit) and the resumed fit by what is left of ``partition.time_budget_s``. The rounds, one of
``starving_views`` or as many as ``partition.grow_data`` asks, are ``rrf.realtime.data_growth``'s.
"""
from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import numpy as np

from rrf.scene.camera import make_camera
from rrf.scene.training_data import Dataset, View, fov_range_of, load_shard, save_npz_atomic, view_samples

#: SeedSequence stream of the added views (apart from the splits' streams).
STREAM = 35


def aimed_views(scene, boxes, per_leaf, width: int, height: int, fov_range, seed: int,
                first_index: int = 0, stream: tuple = ()) -> list[View]:
    """``per_leaf`` views (one count for all, or one per box) aimed at each box of ``boxes``
    ((lo, hi), (L, 3) each; module doc), their light and camera indices from ``first_index`` on;
    drawn from the SeedSequence ``[seed, STREAM, *stream]`` (a growth round passes its index)."""
    lo, hi = (np.asarray(b, np.float64).reshape(-1, 3) for b in boxes)
    counts = np.broadcast_to(np.asarray(per_leaf, np.int64), (len(lo),))
    n = int(counts.sum())
    entropy = [int(seed), STREAM, *(int(s) for s in stream)]
    rl, rc, rt, rf = (np.random.default_rng(s) for s in np.random.SeedSequence(entropy).spawn(4))
    lights = scene.light_box[0] + rl.random((n, 3)) * (scene.light_box[1] - scene.light_box[0])
    origins = scene.camera_box[0] + rc.random((n, 3)) * (scene.camera_box[1] - scene.camera_box[0])
    blo, bhi = np.repeat(lo, counts, axis=0), np.repeat(hi, counts, axis=0)
    targets = blo + (0.25 + 0.5 * rt.random((n, 3))) * (bhi - blo)
    flo, fhi = fov_range_of(scene, fov_range)
    fovs = flo + rf.random(n) * (fhi - flo)
    views = []
    for i in range(n):
        t = targets[i] if np.linalg.norm(targets[i] - origins[i]) > 1e-6 else targets[i] + np.array([0.0, 0.0, -1e-3])
        cam = make_camera(origins[i], t, scene.defaults.camera_up, float(fovs[i]), int(width), int(height))
        views.append(View(lights[i], cam, first_index + i, first_index + i))
    return views


def views_dataset(scene, views: list[View], spp: int, seed: int, first_view_id: int, stream: tuple = (),
                  cache: Path | None = None, until: float | None = None) -> tuple[Dataset, int]:
    """(the training samples of the first k of ``views``, k): ``training_data.view_samples``, view
    k's path-tracer seed from the SeedSequence ``[seed, STREAM, *stream, k]``, view ids from
    ``first_view_id`` on; all of them, or (``until``: a ``time.perf_counter`` deadline) those begun
    before it, one at least. With ``cache`` (a folder) each view's samples are kept in
    ``<cache>/<key>.npz``, the key hashing the view, its seed and spp, so a rerun traces none of
    them again; ``fresh_seconds`` counts the views traced by this call."""
    from report.progress import progress

    rows, seconds, fresh = [], 0.0, 0.0
    bar = progress(len(views), f"data added views (round {stream[0] if stream else 0})", "view")
    for k, v in enumerate(views):
        if until is not None and rows and time.perf_counter() > until:
            break
        vseed = int(np.random.SeedSequence([int(seed), STREAM, *(int(s) for s in stream), k]).generate_state(1)[0])
        s, made = _cached_view_samples(scene, v, int(spp), vseed, cache)
        made_s = float(s.pop("seconds"))
        seconds += made_s
        fresh += made_s if made else 0.0
        m = len(s["target"])
        s.update(view_id=np.full(m, first_view_id + k, np.int32), light_id=np.full(m, v.light_index, np.int32),
                 camera_id=np.full(m, v.camera_index, np.int32))
        rows.append(s)
        bar.update(1)
    bar.close()
    cat = {key: np.concatenate([r[key] for r in rows]) for key in rows[0]}
    names = [k for k in cat if k not in ("target", "pixel", "view_id", "light_id", "camera_id")]
    return Dataset({n: cat[n] for n in names}, cat["target"], cat["view_id"], cat["light_id"], cat["camera_id"],
                   seconds, fresh), len(rows)


def view_key(view: View, spp: int, seed: int) -> str:
    """What determines one added view's samples in a dataset's folder (the scene and the data spec
    key the folder): its light, camera, indices (the pose of a movable object), spp and seed."""
    c = view.camera
    blob = json.dumps({"light": np.asarray(view.light, np.float64).tolist(), "origin": np.asarray(c.origin).tolist(),
                       "target": np.asarray(c.target).tolist(), "up": np.asarray(c.up).tolist(), "fov": float(c.fov),
                       "size": [int(c.width), int(c.height)], "index": [int(view.light_index), int(view.camera_index)],
                       "spp": int(spp), "seed": int(seed)}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def _cached_view_samples(scene, view: View, spp: int, seed: int, cache: Path | None) -> tuple[dict, bool]:
    """(samples with their trace ``seconds``, traced now): from ``cache`` when there, else traced
    (and written atomically there)."""
    path = None if cache is None else Path(cache) / f"{view_key(view, spp, seed)}.npz"
    if path is not None and path.exists():
        s = load_shard(path)
        if s is not None:
            return s, False
    t0 = time.perf_counter()
    s = view_samples(scene, view, spp, seed=seed)
    s["seconds"] = np.array(time.perf_counter() - t0)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        save_npz_atomic(path, s)
    return s, True


def extended(train: Dataset, extra: Dataset) -> Dataset:
    """The training split with the added views' samples after its own."""
    missing = set(train.arrays) ^ set(extra.arrays)
    if missing:
        raise ValueError(f"the added views' attributes differ from the training split's: {sorted(missing)}")
    cat = lambda a, b: np.concatenate([a, b])
    return Dataset({n: cat(a, extra.arrays[n]) for n, a in train.arrays.items()}, cat(train.target, extra.target),
                   cat(train.view_id, extra.view_id), cat(train.light_id, extra.light_id),
                   cat(train.camera_id, extra.camera_id), train.seconds + extra.seconds,
                   train.fresh_seconds + extra.fresh_seconds)


def starved_children(tree, leaf_ids, positions: np.ndarray, split_rule: str = "box"):
    """(lo, hi), (L, 3) each: per leaf of ``leaf_ids`` the box of the child its split would give
    (``partition.child_boxes`` at the fit's ``split_rule``) with fewer of the samples ``positions``
    in it. A child box without surfaces in it stays empty whatever views are added."""
    from rrf.model import partition

    lo, hi = [], []
    for l in leaf_ids:
        plane = None
        if split_rule == "samples":
            n = int(tree.leaf_node[int(l)])
            plane = partition.sample_split_plane(np.asarray(tree.lo[n]), np.asarray(tree.hi[n]), positions)
        kids = partition.child_boxes(tree, int(l), plane)
        counts = samples_in_boxes(positions, (np.stack([k[0] for k in kids]), np.stack([k[1] for k in kids])))
        a, b = kids[int(np.argmin(counts))]
        lo.append(a)
        hi.append(b)
    return np.asarray(lo, np.float64).reshape(-1, 3), np.asarray(hi, np.float64).reshape(-1, 3)


def samples_in_boxes(positions: np.ndarray, boxes) -> list[int]:
    """Samples whose position lies in each box [lo, hi] (closed), for the record."""
    lo, hi = (np.asarray(b, np.float64).reshape(-1, 3) for b in boxes)
    p = np.asarray(positions, np.float64)
    return [int(np.all((p >= a) & (p <= b), axis=1).sum()) for a, b in zip(lo, hi)]
