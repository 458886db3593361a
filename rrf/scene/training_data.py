"""Training data of indirect radiance: sampled lights and cameras, pixel-centre samples, Mitsuba targets.

Splits: ``train``, ``val`` and ``test`` draw their own light positions (uniform in the scene's
``light_box``) and cameras (origins uniform in ``camera_box`` looking at points uniform in
``target_box``, horizontal fov uniform in the scene's fov range), from independent streams of one
seed, so validation and test measure generalisation to unseen lights and views. Every hit pixel of a
view is one sample with attributes (x_p, v, l, n, a) and an indirect target ``s+``.

Coverage (``DataSpec.layout``): ``independent`` (the default) gives each of a split's
``lights x cameras`` views its own light, its own camera and its own fov, so at the same sample
budget the training set sees lights x cameras distinct lights and cameras instead of lights + cameras
(a 24 x 6 grid: 24 lights, 6 cameras, 6 view directions per surface point); ``grid`` pairs every
light with every camera at the scene's default fov. :func:`coverage` reports it.
``user_views`` draws the benchmark's user-like configurations from a stream of their own.

Targets: Mitsuba's path tracer at ``spp`` samples per pixel, indirect = path(-1) - path(2) with the
same seed (exact cancellation of direct light). Fireflies: light boxes keep the light >= 0.2 units
from every surface, which bounds the 1/r^2 of the second vertex by 25; targets are not clamped
(clamping would bias the regression); the residual noise is measured by the benchmark as the
relMSE between two independent references.

Noise estimate (``generate_split(..., noise=True)``, used for the validation split): every view is
traced a second time at the same spp with an independent seed (``target_b``). For independent
estimates a, b of the same mean, ``0.5 * (a - b)^2`` is an unbiased estimate of the variance of a,
per sample and channel (:func:`noise_variance`); the adaptive fit turns it into each leaf's noise
floor. ``target`` is unchanged, so the metrics measured against it stay comparable.

Cache: ``cache_dir/<key>/<split>_<k>.npz``, one shard per ``views_per_shard`` views, written
atomically; the key hashes everything that determines the data, so a rerun reuses finished shards
and an interrupted run resumes at the first missing shard. The second estimate lives in its own
shard files ``<split>_noise_<k>.npz`` (``target_b``, ``pixel``), so a cache made without it is
completed by tracing only the missing estimates; no finished shard is ever rewritten. A shard is made
by itself (``load_or_make_shard``, ``load_or_make_noise_shard``), so the jobs of an array can share
one dataset's shards (``rrf.realtime.distributed``).
"""
from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from frames.atomic import write_atomic, write_json_atomic

from rrf.scene.camera import Camera, make_camera
from rrf.scene.gbuffer import faces_away, trace_gbuffer
from rrf.scene.reference import trace_paths
from rrf.scene.load import LoadedScene
from rrf.scene.validation import check_fov_range

# 2: per-view light, camera and fov (layout), fov range in the key; 3: no samples from pixels facing
# away from a one-sided BSDF (shaded_pixels)
DATA_VERSION = 3
SPLITS = ("train", "val", "test")
LAYOUTS = ("independent", "grid")
USER_STREAM = 1_000  # SeedSequence stream of user_views (the splits use 0, 1, 2)


@dataclass(frozen=True)
class DataSpec:
    """What determines a dataset (besides the scene)."""

    lights: dict  # split -> number of light positions
    cameras: dict  # split -> number of cameras
    width: int
    height: int
    spp: int
    views_per_shard: int
    seed: int
    layout: str = "independent"  # LAYOUTS
    fov_range: tuple | None = None  # (lo, hi) horizontal degrees; None: the scene's default (fov_range_of)


class View(NamedTuple):
    light: np.ndarray  # (3,) world
    camera: Camera
    light_index: int
    camera_index: int


class Dataset(NamedTuple):
    """Samples of one split: per-attribute arrays (N, w) float32, targets (N, 3), view ids (N,)."""

    arrays: dict
    target: np.ndarray
    view_id: np.ndarray
    light_id: np.ndarray
    camera_id: np.ndarray
    seconds: float  # generation time of all its shards (when they were made)
    fresh_seconds: float  # generation time spent by this call (0 when every shard was cached)
    target_b: np.ndarray | None = None  # (N, 3) second, independent estimate of target (noise=True)

    @property
    def size(self) -> int:
        return len(self.target)


def _uniform(rng: np.random.Generator, box: np.ndarray, n: int) -> np.ndarray:
    return box[0] + rng.random((n, 3)) * (box[1] - box[0])


FOV_SPREAD = 0.2  # default fov range: the scene's camera fov -+ 20 %


def fov_range_of(scene: LoadedScene, fov_range=None) -> tuple[float, float]:
    """The fov range views are drawn from: ``fov_range`` when given, else the scene's default
    camera fov -+ FOV_SPREAD."""
    if fov_range is None:
        f = float(scene.defaults.camera_fov)
        fov_range = (f * (1.0 - FOV_SPREAD), f * (1.0 + FOV_SPREAD))
    return check_fov_range(fov_range)


def _cameras(scene: LoadedScene, origins, targets, fovs, width: int, height: int) -> list[Camera]:
    cams = []
    for o, t, f in zip(origins, targets, fovs):
        if np.linalg.norm(t - o) < 1e-6:
            t = t + np.array([0.0, 0.0, -1e-3])
        cams.append(make_camera(o, t, scene.defaults.camera_up, float(f), width, height))
    return cams


def random_views(scene: LoadedScene, n: int, width: int, height: int, fov_range, seed_seq: np.random.SeedSequence
                 ) -> list[View]:
    """``n`` views, each its own light (uniform in light_box), camera (origin uniform in camera_box,
    target uniform in target_box) and horizontal fov (uniform in ``fov_range``), from ``seed_seq``."""
    rl, rc, rt, rf = (np.random.default_rng(s) for s in seed_seq.spawn(4))
    lo, hi = check_fov_range(fov_range)
    lights = _uniform(rl, scene.light_box, n)
    origins = _uniform(rc, scene.camera_box, n)
    targets = _uniform(rt, scene.target_box, n)
    fovs = lo + rf.random(n) * (hi - lo)
    cams = _cameras(scene, origins, targets, fovs, width, height)
    return [View(lights[i], cams[i], i, i) for i in range(n)]


def sample_views(scene: LoadedScene, split: str, n_lights: int, n_cameras: int, width: int, height: int, seed: int,
                 layout: str = "independent", fov_range=None) -> list[View]:
    """The ``n_lights * n_cameras`` views of one split, drawn from a split-specific stream.

    ``independent``: every view its own light, camera and fov (in ``fov_range_of(scene, fov_range)``);
    ``grid``: every light with every camera, at the scene's default fov."""
    if n_lights < 1 or n_cameras < 1:
        raise ValueError(f"data: {split} needs at least one light and one camera, got {n_lights} and {n_cameras}")
    if layout not in LAYOUTS:
        raise ValueError(f"data.layout must be one of {', '.join(LAYOUTS)}, got {layout!r}")
    ss = np.random.SeedSequence([seed, SPLITS.index(split)])
    if layout == "independent":
        return random_views(scene, n_lights * n_cameras, width, height, fov_range_of(scene, fov_range), ss)
    rl, rc, rt = (np.random.default_rng(s) for s in ss.spawn(3))
    lights = _uniform(rl, scene.light_box, n_lights)
    origins = _uniform(rc, scene.camera_box, n_cameras)
    targets = _uniform(rt, scene.target_box, n_cameras)
    cams = _cameras(scene, origins, targets, np.full(n_cameras, scene.defaults.camera_fov), width, height)
    return [View(lights[i], cams[j], i, j) for i in range(n_lights) for j in range(n_cameras)]


def spec_views(scene: LoadedScene, spec: DataSpec, split: str) -> list[View]:
    """The views of one split of ``spec``."""
    return sample_views(scene, split, spec.lights[split], spec.cameras[split], spec.width, spec.height, spec.seed,
                        spec.layout, spec.fov_range)


def user_views(scene: LoadedScene, n: int, width: int, height: int, seed: int, fov_range=None) -> list[View]:
    """``n`` user-like configurations (light, camera, fov) inside the scene's boxes, from a stream
    of their own (``USER_STREAM``; no split draws from it), so they are neither training, validation
    nor test views."""
    if n < 1:
        raise ValueError(f"the user-like split needs at least one configuration, got {n}")
    return random_views(scene, int(n), width, height, fov_range_of(scene, fov_range),
                        np.random.SeedSequence([int(seed), USER_STREAM]))


def coverage(views: list[View], samples: int | None = None) -> dict:
    """How much of light and view space a list of views covers: distinct lights, cameras (origin,
    target, fov) and fovs, the fov range, and ``samples`` beside it."""
    lights = {tuple(np.round(v.light, 9)) for v in views}
    cams = {tuple(np.round(np.r_[v.camera.origin, v.camera.target, v.camera.fov], 9)) for v in views}
    fovs = np.array([float(v.camera.fov) for v in views]) if views else np.zeros(0)
    out = {"views": len(views), "distinct_lights": len(lights), "distinct_cameras": len(cams),
           "distinct_fovs": int(len(np.unique(np.round(fovs, 9)))),
           "fov_range": [float(fovs.min()), float(fovs.max())] if len(fovs) else None}
    if samples is not None:
        out["samples"] = int(samples)
    return out


def dataset_key(scene: LoadedScene, spec: DataSpec) -> str:
    from rrf.scene import poses

    moving = {"movable": poses.key(scene)} if poses.key(scene) else {}  # a static scene keeps its key
    blob = json.dumps(
        {
            **moving,
            "v": DATA_VERSION,
            "scene": scene.fingerprint,
            "boxes": [scene.light_box.tolist(), scene.camera_box.tolist(), scene.target_box.tolist()],
            "intensity": scene.light_intensity.tolist(),
            "spec": spec.__dict__,
            "fov_range": list(fov_range_of(scene, spec.fov_range)) if spec.layout == "independent" else None,
            "fov": float(scene.defaults.camera_fov),
        },
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def shaded_pixels(scene: LoadedScene, g) -> np.ndarray:
    """(H * W,) bool: the pixels a view contributes samples from, the hits but those facing away
    from a one-sided BSDF (``gbuffer.faces_away``: their radiance is 0 by Mitsuba's definition, and
    the renderer shades them so without asking the network)."""
    return (g.hit & ~faces_away(scene, g)).reshape(-1)


def view_samples(scene: LoadedScene, view: View, spp: int, seed: int) -> dict:
    """Attributes and the indirect target of every shaded pixel (:func:`shaded_pixels`) of one view (float32 arrays). In a scene
    with declared movable objects the view's own pose (rrf.scene.poses) is applied for the trace and
    recorded (``pose_<id>`` columns; the objects' positions and normals in their rest frames)."""
    from rrf.scene import poses

    scene.set_light(view.light)
    pose_cols = poses.apply_view_pose(scene, view)
    try:
        tv = trace_gbuffer(scene, view.camera)
        g = poses.localize(scene, tv.gbuffer)
        hit = shaded_pixels(scene, tv.gbuffer)
        o, d = tv.origins[hit], tv.dirs[hit]
        full = trace_paths(scene, o, d, spp, seed, -1)
        direct = trace_paths(scene, o, d, spp, seed, 2)
    finally:
        poses.rest(scene)
    n = int(hit.sum())
    flat = lambda a, w: a.reshape(-1, w)[hit].astype(np.float32)
    return {
        **{k: np.broadcast_to(v, (n, v.size)).copy() for k, v in pose_cols.items()},
        "position": flat(g.position, 3),
        "view": flat(g.view, 3),
        "light": np.broadcast_to(view.light.astype(np.float32), (n, 3)).copy(),
        "normal": flat(g.normal, 3),
        "diffuse": flat(g.diffuse, 3),
        "specular": flat(g.specular, 3),
        "roughness": flat(g.roughness, 1),
        "target": (full - direct).astype(np.float32),
        "pixel": np.nonzero(hit)[0].astype(np.int32),
    }


def view_target(scene: LoadedScene, view: View, spp: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(indirect target (n, 3) float32, hit pixel indices (n,)) of one view: the target of
    :func:`view_samples` with another seed, without the attributes (at the view's same pose)."""
    from rrf.scene import poses

    scene.set_light(view.light)
    poses.apply_view_pose(scene, view)
    try:
        tv = trace_gbuffer(scene, view.camera)
        hit = shaded_pixels(scene, tv.gbuffer)
        o, d = tv.origins[hit], tv.dirs[hit]
        full = trace_paths(scene, o, d, spp, seed, -1)
        direct = trace_paths(scene, o, d, spp, seed, 2)
    finally:
        poses.rest(scene)
    return (full - direct).astype(np.float32), np.nonzero(hit)[0].astype(np.int32)


def noise_variance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unbiased per-sample, per-channel variance of one estimate from two independent ones:
    E[0.5 (a - b)^2] = Var(a) when a and b are independent with equal means and variances."""
    d = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    return 0.5 * d * d


def _view_seed(spec: DataSpec, split: str, vid: int, second: bool = False) -> int:
    """Path-tracer seed of view ``vid``; the second estimate draws from a stream of its own."""
    stream = SPLITS.index(split) + (len(SPLITS) if second else 0)
    return spec.seed * 1_000_003 + stream * 100_003 + vid


def save_npz_atomic(path: Path, arrays: dict) -> None:
    """Write ``arrays`` to the .npz ``path`` atomically (a reader never sees a partial file)."""

    def _write(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)

    write_atomic(path, _write, suffix=".tmp.npz")


def load_shard(path: Path) -> dict | None:
    """The arrays of an .npz file, or None when it cannot be read (it is made again)."""
    try:
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    except Exception:
        return None  # a damaged shard is regenerated


def load_or_make_noise_shard(scene: LoadedScene, spec: DataSpec, split: str, k: int, chunk: list, shard: dict,
                             root: Path, bar) -> tuple[dict, float]:
    """The second-estimate shard of data shard k (loaded, or traced and written); (arrays, seconds made)."""
    path = shard_path(root, split, k, noise=True)
    noise = load_shard(path) if path.exists() else None
    if noise is not None and np.array_equal(noise.get("pixel"), shard["pixel"]):
        bar.update(len(chunk))
        return noise, 0.0
    t0 = time.perf_counter()
    per = max(1, spec.views_per_shard)
    tb, px = [], []
    for vi, v in enumerate(chunk):
        t, p = view_target(scene, v, spec.spp, seed=_view_seed(spec, split, k * per + vi, second=True))
        tb.append(t)
        px.append(p)
        bar.update(1)
    noise = {"target_b": np.concatenate(tb), "pixel": np.concatenate(px)}
    if not np.array_equal(noise["pixel"], shard["pixel"]):
        raise RuntimeError(f"{split} shard {k}: the second trace hits other pixels than the cached shard")
    noise["seconds"] = np.array(time.perf_counter() - t0)
    save_npz_atomic(path, noise)
    return noise, float(noise["seconds"])


def dataset_root(scene: LoadedScene, spec: DataSpec, cache_dir: str | os.PathLike) -> Path:
    """The cache folder of the dataset (``cache_dir/<key>``), made with its ``spec.json``."""
    root = Path(cache_dir) / dataset_key(scene, spec)
    root.mkdir(parents=True, exist_ok=True)
    meta = root / "spec.json"
    if not meta.exists():
        write_json_atomic(meta, {"scene": scene.fingerprint, "spec": spec.__dict__, "version": DATA_VERSION})
    return root


def split_shards(views: list, spec: DataSpec) -> list[list]:
    """The views of a split cut into shards of ``views_per_shard`` (the last one may be short)."""
    per = max(1, spec.views_per_shard)
    return [views[i : i + per] for i in range(0, len(views), per)]


def shard_path(root: Path, split: str, k: int, noise: bool = False) -> Path:
    """Shard k's file: ``<split>_<k>.npz``, or its second estimate ``<split>_noise_<k>.npz``."""
    return root / (f"{split}_noise_{k:04d}.npz" if noise else f"{split}_{k:04d}.npz")


def load_or_make_shard(scene: LoadedScene, spec: DataSpec, split: str, k: int, chunk: list, root: Path,
                       bar) -> tuple[dict, float]:
    """Data shard k of a split (its ``chunk`` of views): loaded when its file is complete, else traced
    and written atomically; (arrays, seconds spent making it now)."""
    path = shard_path(root, split, k)
    shard = load_shard(path) if path.exists() else None
    if shard is not None:
        bar.update(len(chunk))
        return shard, 0.0
    t0 = time.perf_counter()
    per = max(1, spec.views_per_shard)
    rows = []
    for vi, v in enumerate(chunk):
        vid = k * per + vi
        s = view_samples(scene, v, spec.spp, seed=_view_seed(spec, split, vid))
        s["view_id"] = np.full(len(s["target"]), vid, np.int32)
        s["light_id"] = np.full(len(s["target"]), v.light_index, np.int32)
        s["camera_id"] = np.full(len(s["target"]), v.camera_index, np.int32)
        rows.append(s)
        bar.update(1)
    shard = {key: np.concatenate([r[key] for r in rows]) for key in rows[0]}
    shard["seconds"] = np.array(time.perf_counter() - t0)
    save_npz_atomic(path, shard)
    return shard, float(shard["seconds"])


def generate_split(scene: LoadedScene, spec: DataSpec, split: str, cache_dir: str | os.PathLike, progress: bool = True,
                   noise: bool = False) -> Dataset:
    """Load or make the shards of one split, then concatenate them. ``noise``: also the second,
    independent estimate of every target (``Dataset.target_b``; its shards count in ``seconds``)."""
    from report.progress import progress as progress_bar

    views = spec_views(scene, spec, split)
    root = dataset_root(scene, spec, cache_dir)
    shards = split_shards(views, spec)
    parts, made_s = [], 0.0
    bar = progress_bar(len(views), f"data {split}", "view", progress)
    for k, chunk in enumerate(shards):
        shard, made = load_or_make_shard(scene, spec, split, k, chunk, root, bar)
        parts.append(shard)
        made_s += made
    bar.close()
    noise_parts = []
    if noise:
        bar = progress_bar(len(views), f"data {split} (2nd estimate)", "view", progress)
        for k, chunk in enumerate(shards):
            part, made = load_or_make_noise_shard(scene, spec, split, k, chunk, parts[k], root, bar)
            noise_parts.append(part)
            made_s += made
        bar.close()
    gen_s = float(sum(float(p.get("seconds", 0.0)) for p in parts + noise_parts))
    cat = {key: np.concatenate([p[key] for p in parts]) for key in parts[0] if key != "seconds"}
    names = ("position", "view", "light", "normal", "diffuse", "specular", "roughness")
    names += tuple(sorted(k for k in cat if k.startswith("pose_")))  # declared movable objects only
    return Dataset(
        arrays={n: cat[n] for n in names},
        target=cat["target"],
        view_id=cat["view_id"],
        light_id=cat["light_id"],
        camera_id=cat["camera_id"],
        seconds=gen_s,
        fresh_seconds=made_s,
        target_b=np.concatenate([p["target_b"] for p in noise_parts]) if noise else None,
    )


def spec_from_config(dcfg, seed: int, fov_range=None) -> DataSpec:
    """A DataSpec from the ``data`` config section and the scene's ``fov_range`` (None: the scene's
    default); validates counts, sizes, the layout and the fov range."""
    for key in ("width", "height", "spp", "views_per_shard"):
        if int(getattr(dcfg, key)) < 1:
            raise ValueError(f"data.{key} must be >= 1, got {getattr(dcfg, key)}")
    layout = str(dcfg.get("layout", "independent") if hasattr(dcfg, "get") else getattr(dcfg, "layout", "independent"))
    if layout not in LAYOUTS:
        raise ValueError(f"data.layout must be one of {', '.join(LAYOUTS)}, got {layout!r}")
    return DataSpec(
        lights={s: int(getattr(dcfg, f"{s}_lights")) for s in SPLITS},
        cameras={s: int(getattr(dcfg, f"{s}_cameras")) for s in SPLITS},
        width=int(dcfg.width),
        height=int(dcfg.height),
        spp=int(dcfg.spp),
        views_per_shard=int(dcfg.views_per_shard),
        seed=int(seed),
        layout=layout,
        fov_range=None if fov_range is None else check_fov_range(fov_range),
    )
