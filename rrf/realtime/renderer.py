"""The real-time RRF renderer: G-buffer, direct light, leaf lookup, RRF evaluation (docs/design.md).

A frame for a camera and K point lights (position, RGB colour relative to the light the model was
trained with, i.e. colour (1, 1, 1) = the scene's light): Mitsuba traces the pixel-centre G-buffer
and one shadow ray per pixel and light (direct), JAX looks up each hit pixel's kd-tree leaf
(traversal) and evaluates the leaves' networks grouped by leaf (rrf), summing ``c_k * Phi(.., l_k)``
over lights by linearity. Stage times are wall-clock seconds measured after each stage's result is
in host or device memory (LLVM and XLA run asynchronously).
"""
from __future__ import annotations

import functools
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from frames.timing import summarize
from rrf.model import ensemble, features, partition
from rrf.model.ensemble.grouped import predict_leaves
from rrf.scene.camera import Camera
from rrf.scene.gbuffer import GBuffer, direct_light, direct_rows, faces_away, frame_of_rows, trace_gbuffer, trace_rows
from rrf.scene.load import LoadedScene
from rrf.scene import poses as posing

STAGES = ("gbuffer", "direct", "traversal", "rrf", "total")


class RenderedFrame(NamedTuple):
    """Linear RGB images (H, W, 3) float32, the G-buffer, and stage times in milliseconds."""

    direct: np.ndarray
    indirect: np.ndarray
    gbuffer: GBuffer
    times_ms: dict

    @property
    def rgb(self) -> np.ndarray:
        return self.direct + self.indirect


def pixel_matrix(g: GBuffer, attributes, light: np.ndarray | None = None) -> np.ndarray:
    """X (N_hit, D) float32 of the hit pixels in the column layout of ``attributes`` (light columns,
    if any, set to ``light``, and ``to_light`` derived from it): one integer gather per attribute
    straight into X (faster than building per-attribute arrays and ``features.assemble``)."""
    idx = np.flatnonzero(g.hit.reshape(-1))
    X = np.empty((idx.size, features.total_width(attributes)), np.float32)
    for name, sl in features.slices(attributes).items():
        if name == "light":
            X[:, sl] = np.asarray(light, np.float32).reshape(1, 3)
        elif name == "to_light":  # derived: after position (always first) is in place
            X[:, sl] = features.to_light(X[:, :3], np.asarray(light, np.float32).reshape(1, 3))
        else:
            X[:, sl] = np.take(getattr(g, name).reshape(-1, sl.stop - sl.start), idx, axis=0)
    return X


def frame_matrix(g: GBuffer, attributes) -> jax.Array:
    """X (H * W, D) float32 of every pixel on the device (background and untraced rows hold the
    G-buffer's zeros): the renderer's static-shape input (no light columns in ``attributes``).

    Each attribute goes to the device as its own contiguous (H * W, w) array (a constant column, such
    as a pose of :class:`rrf.scene.poses.PosedGBuffer`, as its w values) and one jitted concatenation
    builds X: numpy's strided column-slice writes into a row-major X are slow at frame sizes."""
    H, W = g.shape
    constant = getattr(g, "constant_column", lambda name: None)
    parts = []
    for name, w in attributes:
        c = constant(name)
        parts.append(np.asarray(c, np.float32).reshape(w) if c is not None
                     else np.ascontiguousarray(getattr(g, name), np.float32).reshape(H * W, w))
    return _columns(tuple(parts), rows=H * W)


@functools.partial(jax.jit, static_argnames=("rows",))
def _columns(parts, rows: int):
    """Concatenate (rows, w) arrays and (w,) constants (broadcast to every row) along columns."""
    return jnp.concatenate([p if p.ndim == 2 else jnp.broadcast_to(p, (rows, p.shape[0])) for p in parts], axis=1)


def predict_from_leaves(model, X, leaf, lights=None, colors=None, light_col: int = -1):
    """Grouped RRF evaluation for samples whose leaves are already known (content-dependent shapes:
    benchmarks of the grouping; the renderer uses :func:`predict_frame`)."""
    pred = predict_leaves(model, X, leaf, None, None if lights is None else np.asarray(lights, np.float32),
                          None if colors is None else np.asarray(colors, np.float32), light_col=light_col)
    return pred.block_until_ready()


def predict_frame(model, X, leaf, hit, lights=None, colors=None, light_col: int = -1, plan=None, pairs=None):
    """The rrf stage with static shapes: X (H*W, D) every pixel, leaf (H*W,) their leaves (host or
    device), hit (H*W,) bool the pixels to shade. Returns (H*W, 3) on the host, 0 where not hit.
    ``pairs`` (:class:`ensemble.BlendSlots` of the hit rows, on the device): blend the leaves (leaf unused)."""
    if pairs is not None:
        pred = ensemble.predict_slots(model, X, pairs, hit, None if lights is None else np.asarray(lights, np.float32),
                                      None if colors is None else np.asarray(colors, np.float32), light_col)
        return np.where(hit[:, None], pred, np.float32(0.0))
    rows = np.flatnonzero(hit).astype(np.int32)
    plan = plan or ensemble.static_plan(X.shape[0], model.num_leaves)
    pred = ensemble.predict_rows(model, X, np.asarray(leaf)[rows], rows, plan,
                                 None if lights is None else np.asarray(lights, np.float32),
                                 None if colors is None else np.asarray(colors, np.float32), light_col)
    return np.where(hit[:, None], np.asarray(pred), np.float32(0.0))


#: Smallest row count of a subset render's compacted arrays; buckets double from here up to the frame.
SUBSET_MIN_ROWS = 256


def subset_buckets(total: int) -> tuple[int, ...]:
    """Static row counts of a subset render of a ``total``-pixel frame: 256, 512, ... (powers of 2
    below ``total``), then ``total`` itself (the whole-frame path). A subset of n pixels runs on the
    smallest bucket >= n: at most 2x the rows it needs, one compile per bucket."""
    total = max(int(total), 1)
    sizes, b = [], SUBSET_MIN_ROWS
    while b < total:
        sizes.append(b)
        b *= 2
    return tuple(sizes) + (total,)


def subset_bucket(n: int, total: int) -> int:
    """The bucket (row count) a subset render of ``n`` of ``total`` pixels runs on."""
    return next(b for b in subset_buckets(total) if b >= int(n))


def _check_lights(lights, colors) -> tuple[np.ndarray, np.ndarray]:
    L = np.asarray(lights, np.float64).reshape(-1, 3)
    C = np.ones_like(L) if colors is None else np.asarray(colors, np.float64).reshape(-1, 3)
    if len(L) == 0:
        raise ValueError("render needs at least one light")
    if L.shape != C.shape:
        raise ValueError(f"{len(L)} light positions but {len(C)} light colours")
    if not (np.isfinite(L).all() and np.isfinite(C).all()):
        raise ValueError("light positions and colours must be finite")
    return L, C


def _direct_over_lights(scene: LoadedScene, view, L: np.ndarray, C: np.ndarray, direct_fn, shape) -> np.ndarray:
    """Direct light (float32, ``shape``) of a traced view summed over lights at L (K, 3) with colours C
    (K, 3) times the scene's intensity (``direct_fn(scene, view)``: gbuffer.direct_light or
    direct_rows); the scene's own light is put back afterwards."""
    if scene.fixed_lights:  # the scene's own lights, as placed: the colour scales them all
        if len(L) != 1 or not np.array_equal(L[0], scene.light_position):
            raise ValueError(f"scene {scene.name} has fixed lights (no light box): render it without light= or lights=")
        return (direct_fn(scene, view) * C[0].astype(np.float32)).astype(np.float32)
    if scene.lit_beside and (len(L) != 1 or not np.array_equal(C[0], np.ones(3))):
        raise ValueError(f"scene {scene.name} has fixed lights beside its movable one: render one light position "
                         "at its own colour (the model's indirect light holds the fixed lights' too)")
    base_intensity = np.array(scene.light_intensity, np.float64)
    base_position = np.array(scene.light_position, np.float64)
    direct = np.zeros(shape, np.float32)
    try:
        for pos, col in zip(L, C):
            scene.set_light(pos, base_intensity * col)
            direct += direct_fn(scene, view)
    finally:
        scene.set_light(base_position, base_intensity)
    return direct


class SubsetTrace(NamedTuple):
    """One frame's traced pixel subset, ready for the rrf stage (:func:`shade_subsets`): the
    G-buffer rows of ``pixels`` (sorted flat indices of an ``shape`` frame; fields (n, 1, ...)), their
    direct light (n, 3) summed over the lights, and the model's complete input rows ``X`` (hit
    pixels x lights, light columns filled in), each with its pixel's row ``row`` (into 0..n-1) and
    the colour ``weight`` (3,) its output is scaled by. ``times_ms``: gbuffer, direct, inputs."""

    shape: tuple
    pixels: np.ndarray
    gbuffer: GBuffer
    direct: np.ndarray
    X: np.ndarray
    row: np.ndarray
    weight: np.ndarray
    times_ms: dict


def trace_subset(scene: LoadedScene, model: ensemble.RRFModel, cam: Camera, lights, colors=None,
                 pixels: np.ndarray | None = None) -> SubsetTrace:
    """Primary and shadow rays for ``pixels`` only, in the scene's current state, and the model's
    input rows of the hit ones (the first half of a subset render; the scene may move afterwards:
    the rows hold everything the rrf stage needs)."""
    L, C = _check_lights(lights, colors)
    names = [n for n, _ in model.attributes]
    if "light" not in names and len(L) != 1:
        raise ValueError("this model was trained for a fixed light: render it with exactly one light")
    pose_cols = posing.pose_columns(scene, names)
    t0 = time.perf_counter()
    view = trace_rows(scene, cam, np.arange(cam.width * cam.height) if pixels is None else pixels)
    g = view.gbuffer
    t1 = time.perf_counter()
    direct = _direct_over_lights(scene, view, L, C, direct_rows, (g.depth.shape[0], 3))
    t2 = time.perf_counter()
    X, row, weight = _subset_rows(scene, model, g, L, C, pose_cols)
    t3 = time.perf_counter()
    return SubsetTrace((cam.height, cam.width), view.pixels, g, direct, X, row, weight,
                       {"gbuffer": 1e3 * (t1 - t0), "direct": 1e3 * (t2 - t1), "inputs": 1e3 * (t3 - t2)})


def _subset_rows(scene: LoadedScene, model: ensemble.RRFModel, g: GBuffer, L: np.ndarray, C: np.ndarray,
                 pose_cols: dict, poses: np.ndarray | None = None):
    """(X, row, weight) of :class:`SubsetTrace` from traced G-buffer rows ``g`` (fields (n, 1, ...)) at
    the state whose object poses are ``poses`` (K, 4, 4; None: the scene's own) and pose columns
    ``pose_cols``: one row block per light (hit pixels, light columns set), the output being
    sum_k c_k * Phi(x, l_k); hit pixels facing away from a one-sided BSDF get no rows (their indirect
    light stays 0, gbuffer.faces_away)."""
    hits = np.flatnonzero(g.hit.reshape(-1))
    away = faces_away(scene, g).reshape(-1)[hits]
    keep = None if not away.any() else ~away  # rows of pixel_matrix (the hits, in order) to keep
    hit_rows = (hits if keep is None else hits[keep]).astype(np.int32)
    gm = posing.model_inputs(scene, g, pose_cols, poses)  # g itself for a static scene

    def rows_of(light=None):
        X = pixel_matrix(gm, model.attributes, light)
        return X if keep is None else X[keep]

    if "light" in [n for n, _ in model.attributes]:
        X = np.concatenate([rows_of(l) for l in L])
        return X, np.tile(hit_rows, len(L)), np.repeat(C.astype(np.float32), hit_rows.size, axis=0)
    return rows_of(), hit_rows, np.broadcast_to(C[0].astype(np.float32), (hit_rows.size, 3))


def one_launch_refusal(scene: LoadedScene, states) -> str | None:
    """Why :func:`trace_subsets_at` cannot trace ``states`` ((camera, light (3,), poses) each) in one
    launch (rrf.scene.interval_trace.unsupported), or None."""
    from rrf.scene.interval_trace import moving_units, unsupported

    return unsupported(scene, moving_units(scene, states))


def trace_subsets_at(scene: LoadedScene, model: ensemble.RRFModel, states, pixels_list) -> tuple[list, dict]:
    """:func:`trace_subset` of ``pixels_list[k]`` at ``states[k]`` = (camera, light position (3,),
    {object id: pose (4, 4)}, the others at rest) for every k, all in one Mitsuba launch and without
    moving the scene (rrf.scene.interval_trace; each state lit by the scene's point light at its own
    position, colour 1). Equal to moving the scene to each state and calling :func:`trace_subset`
    (hits on a moving object to float32 rounding). Returns the traces and the stage times in ms
    {"launch": the one trace, "inputs": the model rows of all states}."""
    from rrf.scene.interval_trace import state_poses, trace_states

    names = [n for n, _ in model.attributes]
    t0 = time.perf_counter()
    rows = trace_states(scene, states, pixels_list)
    t1 = time.perf_counter()
    out = []
    for (cam, light, poses), r in zip(states, rows):
        L, C = _check_lights(np.asarray(light, np.float64)[None], None)
        P = state_poses(scene, poses)
        X, row, weight = _subset_rows(scene, model, r.gbuffer, L, C, posing.pose_columns(scene, names, P), P)
        out.append(SubsetTrace((cam.height, cam.width), r.pixels, r.gbuffer, r.direct, X, row, weight, {}))
    t2 = time.perf_counter()
    return out, {"launch": 1e3 * (t1 - t0), "inputs": 1e3 * (t2 - t1)}


def shade_subsets(model: ensemble.RRFModel, traces, blend: float = ensemble.BLEND_WIDTH) -> tuple[list, dict]:
    """The rrf stage of several :func:`trace_subset` results of one frame size in one jitted run
    (lookup or blended pairs, grouped networks) per chunk of at most H * W rows, each chunk padded to
    the smallest of :func:`subset_buckets` (so no frame content recompiles). Returns each trace's
    indirect rows (n, 3) float32 (0 where not hit) and the stage times {"traversal", "rrf"} in ms."""
    traces = list(traces)
    if not traces:
        return [], {"traversal": 0.0, "rrf": 0.0}
    shapes = {tuple(t.shape) for t in traces}
    if len(shapes) != 1:
        raise ValueError(f"shade_subsets: traces of different frame sizes {sorted(shapes)}")
    H, W = shapes.pop()
    total = H * W
    X = np.concatenate([t.X for t in traces]) if len(traces) > 1 else traces[0].X
    weight = np.concatenate([t.weight for t in traces]) if len(traces) > 1 else traces[0].weight
    out = np.zeros((X.shape[0], 3), np.float32)
    times = {"traversal": 0.0, "rrf": 0.0}
    for lo in range(0, X.shape[0], total):
        n = min(total, X.shape[0] - lo)
        rows = subset_bucket(n, total)
        Xp = np.zeros((rows, X.shape[1]), np.float32)
        Xp[:n] = X[lo:lo + n]
        hit = np.zeros(rows, bool)
        hit[:n] = True
        t0 = time.perf_counter()
        Xd = jax.device_put(Xp)
        pairs, leaf = None, None
        if blend > 0 and model.overlap > 0:
            pairs = ensemble.blend_slots(model, Xd, hit, blend)
            jax.block_until_ready(pairs.src)
        else:
            leaf = np.asarray(partition.lookup(model.tree, Xd[:, :3]))
        t1 = time.perf_counter()
        out[lo:lo + n] = predict_frame(model, Xd, leaf, hit, pairs=pairs)[:n]
        t2 = time.perf_counter()
        times["traversal"] += 1e3 * (t1 - t0)
        times["rrf"] += 1e3 * (t2 - t1)
    out *= weight
    res, k = [], 0
    for t in traces:
        ind = np.zeros((t.pixels.size, 3), np.float32)
        np.add.at(ind, t.row, out[k:k + t.row.size])
        k += t.row.size
        res.append(ind)
    return res, times


def subset_image(trace: SubsetTrace, rows: np.ndarray) -> np.ndarray:
    """(H, W, 3) image with ``rows`` (n, 3) at the trace's pixels, 0 elsewhere."""
    H, W = trace.shape
    img = np.zeros((H * W, 3), np.float32)
    img[trace.pixels] = rows
    return img.reshape(H, W, 3)


def render_frame(scene: LoadedScene, model: ensemble.RRFModel, cam: Camera, lights, colors=None,
                 pixels: np.ndarray | None = None, blend: float = ensemble.BLEND_WIDTH,
                 poses: dict | None = None) -> RenderedFrame:
    """Render one frame; ``lights`` (K, 3) world positions, ``colors`` (K, 3) relative RGB.

    ``poses`` {object id: (translation (3,), angle degrees)}: move those declared movable objects
    there first (they stay there). A model with pose attributes (rrf.scene.poses) reads every declared
    object's pose from the scene; a pose outside its declared range is a one-line ValueError.

    ``pixels`` (flat row-major indices): trace rays and shade only those pixels (the B-frames'
    re-render of failed pixels); every other pixel comes back black and untraced (G-buffer
    background). A shaded pixel's value equals the full frame's at that pixel.

    Static shapes: the lookup and the grouped kernel see the whole frame (H * W rows, padded
    tile plan of :func:`ensemble.static_plan`), so the number of hit or traced pixels and the
    leaves they hit never recompile anything. A subset render (``pixels``) runs them on the traced
    pixels only, compacted into the smallest of :func:`subset_buckets` (256, 512, ... rows, then
    the whole frame) that holds them, so its cost follows the pixel count. What still compiles
    (once each): a new frame size, each subset bucket on first use (:func:`warm_up` compiles them
    all), a new number of lights, a new model (tree depth, leaves, attributes, hidden sizes).

    ``blend`` (fraction of the model's training overlap, 0 = off): points near a leaf boundary
    blend the leaves whose training boxes contain them (partition's blending notes); the traversal
    stage then also computes the (leaf, weight) pairs.
    """
    L, C = _check_lights(lights, colors)
    if poses:
        posing.set_poses(scene, poses)
    if pixels is not None:
        return _render_subset(scene, model, cam, L, C, pixels, blend)
    return _render_whole(scene, model, cam, L, C, blend)


def _render_subset(scene: LoadedScene, model: ensemble.RRFModel, cam: Camera, L: np.ndarray, C: np.ndarray,
                   pixels: np.ndarray, blend: float) -> RenderedFrame:
    """:func:`render_frame` of the ``pixels`` only: traced, compacted and shaded as one subset."""
    t0 = time.perf_counter()
    tr = trace_subset(scene, model, cam, L, C, pixels)
    (rows,), st = shade_subsets(model, [tr], blend)
    g = frame_of_rows(tr.gbuffer, tr.pixels, *tr.shape)
    t1 = time.perf_counter()
    times = {"gbuffer": tr.times_ms["gbuffer"], "direct": tr.times_ms["direct"],
             "traversal": tr.times_ms["inputs"] + st["traversal"], "rrf": st["rrf"]}
    times["total"] = 1e3 * (t1 - t0)
    return RenderedFrame(subset_image(tr, tr.direct), subset_image(tr, rows), g, times)


def _render_whole(scene: LoadedScene, model: ensemble.RRFModel, cam: Camera, L: np.ndarray, C: np.ndarray,
                  blend: float) -> RenderedFrame:
    """:func:`render_frame` of every pixel: the static-shape whole-frame path."""
    pose_cols = posing.pose_columns(scene, [n for n, _ in model.attributes])
    t0 = time.perf_counter()
    view = trace_gbuffer(scene, cam)
    g = view.gbuffer
    t1 = time.perf_counter()
    direct = _direct_over_lights(scene, view, L, C, direct_light, (*g.shape, 3))
    t2 = time.perf_counter()
    names = [n for n, _ in model.attributes]
    hit = g.hit.reshape(-1)
    uses_light = "light" in names
    if not uses_light and len(L) != 1:
        raise ValueError("this model was trained for a fixed light: render it with exactly one light")
    if hit.any():
        attrs = features.without(model.attributes, "light") if uses_light else model.attributes
        gm = posing.model_inputs(scene, g, pose_cols)
        # the leaves need the positions only: their program is dispatched first and runs on the
        # device while the host assembles the rest of X
        pos = jax.device_put(np.ascontiguousarray(gm.position, np.float32).reshape(-1, 3))
        pairs = leaf = None
        if blend > 0 and model.overlap > 0:  # lookup, weights and pair grouping stay on the device
            pairs = ensemble.blend_slots(model, pos, hit, blend)
        else:
            leaf = partition.lookup(model.tree, pos)
        X = frame_matrix(gm, attrs)
        if pairs is not None:
            jax.block_until_ready(pairs.src)
        else:
            leaf = np.asarray(leaf)
        t3 = time.perf_counter()
        if uses_light:
            col, _ = features.light_block(model.attributes)
            indirect = predict_frame(model, X, leaf, hit, L, C, col, pairs=pairs)
        else:
            indirect = predict_frame(model, X, leaf, hit, pairs=pairs) * C[0].astype(np.float32)
        away = faces_away(scene, g).reshape(-1)
        if away.any():  # Mitsuba's one-sided BSDFs reflect nothing toward a view below their hemisphere
            indirect = np.where(away[:, None], np.float32(0), indirect)
        t4 = time.perf_counter()
    else:
        indirect = np.zeros((hit.size, 3), np.float32)
        t3 = t4 = time.perf_counter()
    times = {"gbuffer": t1 - t0, "direct": t2 - t1, "traversal": t3 - t2, "rrf": t4 - t3, "total": t4 - t0}
    return RenderedFrame(direct, indirect.reshape(*g.shape, 3), g, {k: 1e3 * v for k, v in times.items()})


def warm_up(scene: LoadedScene, model: ensemble.RRFModel, cam: Camera, lights, colors=None) -> None:
    """Compile everything a sequence of ``cam``'s frame size can call: one full render and one
    subset render per bucket of :func:`subset_buckets` (B-frames' re-renders then never compile)."""
    render_frame(scene, model, cam, lights, colors)
    total = cam.width * cam.height
    for b in subset_buckets(total):
        spread = np.linspace(0, total - 1, b).astype(np.int64)  # across the frame: some pixels hit
        render_frame(scene, model, cam, lights, colors, pixels=spread)


def scene_light_set(scene: LoadedScene, light=None, lights=None, colors=None) -> tuple[np.ndarray, np.ndarray]:
    """(L, C) for :func:`render_frame` of a scene with several point lights under its light box
    (rrf.scene.point_lights): every point light at its XML position and intensity, the movable ones at
    ``lights`` (M, 3), or at ``light`` (3,) when there is one. ValueError (one line) for colours (the
    file's are used), both ``light`` and ``lights``, or a count that is not the movable lights'."""
    from rrf.scene.point_lights import light_set

    if colors is not None:
        raise ValueError(f"scene {scene.name} has several point lights: their colours are the file's (no light_colors=)")
    if light is not None and lights is not None:
        raise ValueError("give light= or lights=, not both")
    positions = lights if lights is not None else (None if light is None else [light])
    return light_set(scene.point_lights, positions, f"scene {scene.name}")


def set_direct_spp(scene: LoadedScene, render_cfg) -> None:
    """Give ``scene`` the samples per pixel of its sampled lights from a config's render section
    (``render.direct_spp`` of an area light, ``render.penumbra_spp`` more where a polygonal area
    light's first samples disagree, ``render.environment_spp`` of an environment or constant
    emitter; rrf.scene.lights). ValueError (one line) below 1 (below 0 for the penumbra)."""
    from rrf.scene.lights import DEFAULT_DIRECT_SPP, DEFAULT_ENVIRONMENT_SPP, DEFAULT_PENUMBRA_SPP

    def count(name: str, default: int, low: int, words: str) -> int:
        n = render_cfg.get(name, default)
        if isinstance(n, bool) or int(n) != n or int(n) < low:
            raise ValueError(f"render.{name} must be an integer >= {low}{words}, got {n}")
        return int(n)

    scene.direct_spp = count("direct_spp", DEFAULT_DIRECT_SPP, 1, "")
    scene.penumbra_spp = count("penumbra_spp", DEFAULT_PENUMBRA_SPP, 0, " (0: none)")
    scene.environment_spp = count("environment_spp", DEFAULT_ENVIRONMENT_SPP, 1, "")


def blend_of(render_cfg) -> float:
    """The ``blend`` argument of :func:`render_frame` from a config's render section."""
    if not bool(render_cfg.get("blend_leaves", True)):
        return 0.0
    w = float(render_cfg.get("blend_width", ensemble.BLEND_WIDTH))
    if not 0.0 < w <= 1.0:
        raise ValueError(f"render.blend_width must be in (0, 1], got {w}")
    return w


MOTION_SWEEPS = (0.35, 0.3, 0.3)  # camera, light, object sweeps (scene units, rrf.scene.extent): the animate command's defaults (experiments.config)


def render_moving(scene: LoadedScene, model, frames: int, width: int, height: int,
                  sweeps=MOTION_SWEEPS, blend: float = ensemble.BLEND_WIDTH) -> tuple[list[dict], dict]:
    """Time frames in motion: ``motion.default_motion`` (the camera slides, the light and the scene's
    movable object move) rendered at u = 0 (the warm-up, excluded) and then at ``frames`` new
    states u = k / frames, each with its own hit pixels and leaves. Returns each timed frame's stage
    times (``RenderedFrame.times_ms``) and per stage the summary (median, min, max, n) in ms. Each
    frame is dropped once timed, as a viewer drops a shown frame (keeping them all would put every
    new frame's arrays on fresh pages and slow its G-buffer). The scene is put back as it was."""
    return render_moving_modes(scene, model, frames, width, height, (blend,), sweeps)[0]


def render_moving_modes(scene: LoadedScene, model, frames: int, width: int, height: int, blends,
                        sweeps=MOTION_SWEEPS) -> list[tuple[list[dict], dict]]:
    """:func:`render_moving` for several ``blend`` settings on the same states: each state is
    rendered once per setting, the order rotated by one per state (so the machine's load falls on
    all alike); per setting (in ``blends`` order) its frames' stage times and stage summaries."""
    from rrf.scene.motion import apply_state, default_motion, object_pivot, state_at
    from rrf.scene.point_lights import frame_lights

    if int(frames) < 1:
        raise ValueError(f"render.motion_frames must be >= 1, got {frames}")
    blends = [float(b) for b in blends]
    motion = default_motion(scene, int(width), int(height), *sweeps)
    pivot = object_pivot(scene, motion.object_id)
    poses = {oid: np.array(scene.poses[scene.object_index(oid)]) for oid in scene.object_ids}
    light = np.array(scene.light_position, np.float64)
    out = [[] for _ in blends]
    try:
        for k in range(int(frames) + 1):
            st = state_at(motion, k / int(frames), pivot)
            apply_state(scene, st)
            r = k % len(blends)
            for i in list(range(r, len(blends))) + list(range(r)):
                out[i].append(render_frame(scene, model, st.camera, *frame_lights(scene, st.light), blend=blends[i]).times_ms)
    finally:
        for oid, M in poses.items():
            if not np.allclose(scene.poses[scene.object_index(oid)], M):
                scene.set_pose(oid, M)
        scene.set_light(light)
    return [(t[1:], {s: summarize([x[s] for x in t[1:]]) for s in STAGES}) for t in out]


def render_timed(scene, model, cam, lights, colors=None, repeats: int = 5,
                 blend: float = ensemble.BLEND_WIDTH) -> tuple[RenderedFrame, dict]:
    """One warm-up render, then ``repeats`` timed ones; the last frame and per stage the summary
    (median, min, max, n) in ms. Each timed frame but the last is dropped before the next (as in
    :func:`render_moving`)."""
    frame = render_frame(scene, model, cam, lights, colors, blend=blend)
    times = []
    for _ in range(max(1, repeats)):
        del frame
        frame = render_frame(scene, model, cam, lights, colors, blend=blend)
        times.append(frame.times_ms)
    return frame, {s: summarize([t[s] for t in times]) for s in STAGES}
