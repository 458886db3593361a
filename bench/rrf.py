"""Measurements behind ``python -m experiments.bench_rrf`` (the issue's targets, reported, not asserted).

Every timing is the median of several runs after a warm-up, with min and max beside it; timers stop
after the result is in host memory (LLVM and XLA run asynchronously). On a shared machine the
numbers are noisy: compare medians measured in the same run only.

- :func:`test_split_sample_errors` / :func:`test_image_errors`: indirect relMSE of the model on the
  test split (unseen lights and cameras), on the dataset's samples and on full images, beside the
  noise of the reference itself. The model is compared with a noisy reference, so in expectation
  ``measured = true error + noise of one reference``; two references with independent seeds differ
  by twice that noise, so ``noise_one = relMSE(ref_a, ref_b) / 2`` and ``true ~= measured - noise_one``.
- :func:`matmul_rate`, :func:`dense_mlp_rate`, :func:`rrf_stage_rates`: RRF evaluation FLOP rates
  (FLOPs = 2 * sum over layers of in * out, per sample and light) against the machine's dense
  float32 matmul rate and against the same layer stack run densely over all pixels.
- Equal-quality comparison with Mitsuba's path tracer: ``rrf.scene.path_tracing`` (spp ladder against an
  independent high-spp reference) and ``report.ladder.time_at_error`` (log-log interpolation).
- :func:`leaf_problem`, :func:`optimizer_curve`, :func:`time_to_error`: Levenberg-Marquardt against Adam on one small fixed-partition problem,
  validation error against training time.
"""
from __future__ import annotations

import time
from functools import partial
from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from report.timing import rate, summarize, time_calls
from frames import metrics
from rrf.model import ensemble, features, mlp, normalize, partition, train
from rrf.model.ensemble import grouped as grouped_prediction
from rrf.scene.camera import Camera


# -------------------------------------------------------------------------------- FLOP rates
def mlp_flops_per_sample(in_dim: int, hidden: Sequence[int], out_dim: int = 3) -> int:
    """2 * sum over layers of in * out (multiply-adds of the weight matrices; biases and tanh not counted)."""
    s = mlp.layer_sizes(in_dim, hidden, out_dim)
    return int(2 * sum(a * b for a, b in zip(s[:-1], s[1:])))


def matmul_rate(n: int = 2048, repeats: int = 7, seed: int = 0) -> dict:
    """The machine's dense float32 matmul rate: jitted jnp.dot of two (n, n) matrices."""
    ka, kb = jax.random.split(jax.random.PRNGKey(seed))
    a = jax.random.normal(ka, (n, n), jnp.float32)
    b = jax.random.normal(kb, (n, n), jnp.float32)
    f = jax.jit(jnp.dot)
    sec, _ = time_calls(lambda: f(a, b).block_until_ready(), repeats, warmup=2)
    flops = 2.0 * n**3
    return {"n": n, "flops": flops, "seconds": sec, "gflops": rate(flops, sec)}


@jax.jit
def _dense_stack(params, x):
    return mlp.apply(params, x)


@jax.jit
def _dense_stack_t(params, xt):
    """Features-major layout: xt (D, N) -> (3, N)."""
    h = xt
    stack = mlp.layers(params)
    for i, (W, b) in enumerate(stack):
        h = W.T @ h + b[:, None]
        if i < len(stack) - 1:
            h = jnp.tanh(h)
    return h


@partial(jax.jit, static_argnames=("chunk",))
def _dense_stack_t_chunked(params, xt, chunk: int):
    """Features-major, ``chunk`` samples at a time (lax.map; activations stay in cache), as the
    grouped kernel runs its tiles. N must be a multiple of chunk."""
    D, N = xt.shape
    out = jax.lax.map(lambda x: _dense_stack_t(params, x), xt.reshape(D, N // chunk, chunk).transpose(1, 0, 2))
    return out.transpose(1, 0, 2).reshape(-1, N)


def dense_mlp_rate(model: ensemble.RRFModel, n_samples: int, repeats: int = 7, num_lights: int = 1,
                   seed: int = 0) -> dict:
    """The model's layer stack run densely over ``n_samples`` x ``num_lights`` rows with ONE network's
    weights: the same matmul shapes as grouped evaluation without grouping, gathers or padding (its
    upper bound), in three layouts: samples-major (``mlp.apply``, (N, D) x (D, H)), features-major
    ((H, D) x (D, N)) and features-major in cache-sized chunks (the grouped kernel's way).
    ``gflops`` is the fastest layout's. Rows are rounded up to a multiple of the chunk."""
    p0 = jax.tree_util.tree_map(lambda a: jnp.asarray(np.asarray(a)[0]), model.params)
    chunk = ensemble.CHUNK_SAMPLES
    rows = -(-int(n_samples) * int(num_lights) // chunk) * chunk
    x = jax.random.uniform(jax.random.PRNGKey(seed), (rows, model.in_dim), jnp.float32, -1.0, 1.0)
    xt = jnp.asarray(np.ascontiguousarray(np.asarray(x).T))
    flops = float(mlp_flops_per_sample(model.in_dim, model.hidden) * rows)
    layouts = {
        "samples_major": lambda: _dense_stack(p0, x).block_until_ready(),
        "features_major": lambda: _dense_stack_t(p0, xt).block_until_ready(),
        "features_major_chunked": lambda: _dense_stack_t_chunked(p0, xt, chunk).block_until_ready(),
    }
    out = {"rows": rows, "flops": flops, "chunk": chunk}
    for name, fn in layouts.items():
        sec, _ = time_calls(fn, repeats, warmup=2)
        out[name] = {"seconds": sec, "gflops": rate(flops, sec)}
    best = min(layouts, key=lambda k: out[k]["seconds"]["median"])
    out.update({"layout": best, "seconds": out[best]["seconds"], "gflops": out[best]["gflops"]})
    return out


def frame_inputs(model: ensemble.RRFModel, gbuffer, lights) -> dict:
    """What the renderer's rrf stage gets for a frame: X (hit pixels; light columns removed when the
    model uses the light), leaf ids, light positions, and the full X with light 0 (for gather)."""
    from rrf.realtime.renderer import frame_matrix, pixel_matrix

    names = [n for n, _ in model.attributes]
    uses_light = "light" in names
    L = np.asarray(lights, np.float32).reshape(-1, 3)
    attrs = features.without(model.attributes, "light") if uses_light else model.attributes
    X = jax.device_put(pixel_matrix(gbuffer, attrs))
    X_full = jax.device_put(pixel_matrix(gbuffer, model.attributes, L[0] if uses_light else None))
    leaf = partition.lookup(model.tree, X[:, :3]).block_until_ready()
    col = features.light_block(model.attributes)[0]
    X_frame = frame_matrix(gbuffer, attrs)  # on the device, what the renderer evaluates: every pixel, static shapes
    leaf_frame = np.asarray(partition.lookup(model.tree, X_frame[:, :3]))
    return {"X": X, "X_full": X_full, "leaf": leaf, "lights": L, "colors": np.ones_like(L), "light_col": col,
            "num_hits": int(X.shape[0]), "X_frame": X_frame, "leaf_frame": leaf_frame, "hit": gbuffer.hit.reshape(-1)}


def rrf_stage_rates(model: ensemble.RRFModel, inputs: dict, repeats: int = 7, gather_repeats: int = 3) -> dict:
    """Grouped evaluation (the renderer's rrf stage: host-side plan + kernel over the whole frame with
    the static plan of ``ensemble.static_plan``) and the naive per-pixel gather, as GFLOP/s, with a
    breakdown of the grouped path (host planning, kernel, padding: ``padded_rows`` counts the rows of
    the tiles in use; the static plan's further tiles are skipped by the kernel)."""
    from rrf.realtime.renderer import predict_frame

    K = len(inputs["lights"])
    N = inputs["num_hits"]
    flops = float(mlp_flops_per_sample(model.in_dim, model.hidden) * N * K)
    uses_light = inputs["light_col"] >= 0

    Xf, leaf_f, hit = inputs["X_frame"], inputs["leaf_frame"], inputs["hit"]
    Lm = model.num_leaves
    splan = ensemble.static_plan(Xf.shape[0], Lm)

    def grouped():
        if uses_light:
            return predict_frame(model, Xf, leaf_f, hit, inputs["lights"], inputs["colors"], inputs["light_col"], splan)
        return predict_frame(model, Xf, leaf_f, hit, plan=splan)

    sec, _ = time_calls(grouped, repeats, warmup=2)
    # breakdown: host planning and the kernel alone
    rows = np.flatnonzero(hit).astype(np.int32)
    leaf_np = np.asarray(leaf_f)[rows]

    def plan():
        return ensemble.grouping_indices(leaf_np, Lm, splan.tile, splan.n_tiles, rows=rows, num_rows=splan.rows)

    plan_sec, (src, dst, tile_leaf) = time_calls(plan, repeats, warmup=1)
    counts = np.bincount(leaf_np, minlength=Lm)
    tile, n_tiles = splan.tile, int(np.sum(-(-counts // splan.tile)))
    lights = jnp.asarray(inputs["lights"] if uses_light else np.zeros((0, 3), np.float32))
    colors = jnp.asarray(inputs["colors"] if uses_light else np.zeros((0, 3), np.float32))
    kern = lambda: np.asarray(grouped_prediction._grouped_kernel(  # noqa: E731
        model.nets, grouped_prediction.Tiles(src, tile_leaf, np.int32(n_tiles)), dst, Xf, lights, colors,
        clip=model.clip, light_col=inputs["light_col"], chunk=splan.chunk))
    kern_sec, _ = time_calls(kern, repeats, warmup=1)
    gsec, _ = time_calls(lambda: np.asarray(ensemble.predict_gather(model, inputs["X_full"])), gather_repeats, warmup=1)
    gflops = float(mlp_flops_per_sample(model.in_dim, model.hidden) * N)  # gather: one light
    return {
        "num_hits": N, "num_lights": K, "flops": flops, "flops_per_sample": mlp_flops_per_sample(model.in_dim, model.hidden),
        "grouped": {"seconds": sec, "gflops": rate(flops, sec)},
        "grouped_breakdown": {
            "plan_seconds": plan_sec, "kernel_seconds": kern_sec, "kernel_gflops": rate(flops, kern_sec),
            "tile": int(tile), "n_tiles": int(n_tiles), "plan_tiles": int(splan.n_tiles), "padded_rows": int(tile * n_tiles),
            "padding_factor": float(tile * n_tiles / max(N, 1)), "leaves_hit": int((counts > 0).sum()),
            "largest_leaf_fraction": float(counts.max() / max(N, 1)),
        },
        "gather": {"seconds": gsec, "gflops": rate(gflops, gsec)},
    }


def blend_cost(blended: list, unblended: list, width: float, target: float) -> dict:
    """Leaf blending's cost from the same states rendered with and without it (lists of per-frame stage
    times, ``RenderedFrame.times_ms``, e.g. of render_moving_modes): per frame the traversal + rrf
    stages (ms; the stages blending changes), their summaries and the ratio of the medians against
    ``target``."""
    if not blended or len(blended) != len(unblended):
        raise ValueError(f"blend_cost: {len(blended)} blended and {len(unblended)} unblended frames")
    ms = lambda frames: summarize([t["traversal"] + t["rrf"] for t in frames])  # noqa: E731
    b, u = ms(blended), ms(unblended)
    ratio = b["median"] / max(u["median"], 1e-9)
    return {"width": float(width), "frames": len(blended), "blended_ms": b, "unblended_ms": u, "ratio": ratio,
            "target": float(target), "target_met": bool(ratio <= target),
            "how": "traversal + rrf per frame, frames of a moving camera, light and object, each state rendered "
                   "with and without blending in alternating order (renderer.render_moving_modes)"}


# ------------------------------------------------------------------------------- test errors
def relmse_hit(x: np.ndarray, ref: np.ndarray, hit: np.ndarray) -> float:
    """relMSE over hit pixels only (H, W, 3 images, hit (H, W))."""
    return metrics.relmse(np.asarray(x)[hit], np.asarray(ref)[hit])


def _noise_summary(measured: float, pair: float) -> dict:
    one = 0.5 * pair
    return {"measured": measured, "ref_pair_relmse": pair, "ref_noise_one": one,
            "est_true": measured - one, "measured_over_noise": measured / one if one > 0 else float("inf")}


def test_split_sample_errors(scene, model: ensemble.RRFModel, test, X_test: np.ndarray, views, spp: int,
                             seed: int) -> dict:
    """Model vs the test split's targets on its samples, and the targets' own noise: each test view is
    traced again at the same spp with an independent seed (``view_samples``)."""
    from rrf.scene.training_data import view_samples

    pred = np.asarray(ensemble.predict_grouped(model, X_test))
    second = np.zeros_like(test.target)
    t0 = time.perf_counter()
    before = np.array(scene.light_position, np.float64)
    try:
        for vid, view in enumerate(views):
            rows = np.flatnonzero(test.view_id == vid)
            s = view_samples(scene, view, spp, seed=seed + vid)  # moves the light to the view's
            if len(s["target"]) != len(rows):
                raise RuntimeError(f"test view {vid}: {len(s['target'])} hit pixels now, {len(rows)} in the dataset")
            second[rows] = s["target"]
    finally:
        scene.set_light(before)
    ref_s = time.perf_counter() - t0
    measured = metrics.relmse(pred, test.target)
    out = _noise_summary(measured, metrics.relmse(second, test.target))
    out.update({"vs_second_ref": metrics.relmse(pred, second),
                "vs_mean_of_refs": metrics.relmse(pred, 0.5 * (test.target + second)),
                "samples": int(len(pred)), "views": len(views), "spp": int(spp), "second_ref_seconds": ref_s})
    return out


def test_image_errors(scene, model: ensemble.RRFModel, views, spp: int, seeds: tuple[int, int]) -> dict:
    """Full test images: RRF indirect (render_frame) vs two independent path-traced references
    (render_reference at the same spp, seeds ``seeds``), over all pixels and over hit pixels."""
    from rrf.scene.reference import render_reference
    from rrf.realtime.renderer import render_frame

    per_view = []
    acc = {k: [] for k in ("all_a", "all_b", "all_pair", "hit_a", "hit_b", "hit_pair", "all_mean", "hit_mean")}
    for vid, view in enumerate(views):
        fr = render_frame(scene, model, view.camera, view.light[None])
        before = np.array(scene.light_position, np.float64)
        scene.set_light(view.light)
        try:
            ra = render_reference(scene, view.camera, spp, seed=seeds[0] + vid)
            rb = render_reference(scene, view.camera, spp, seed=seeds[1] + vid)
        finally:
            scene.set_light(before)
        hit = fr.gbuffer.hit
        x, a, b = fr.indirect, ra.indirect, rb.indirect
        m = 0.5 * (a + b)
        row = {"all_a": metrics.relmse(x, a), "all_b": metrics.relmse(x, b), "all_pair": metrics.relmse(b, a),
               "hit_a": relmse_hit(x, a, hit), "hit_b": relmse_hit(x, b, hit), "hit_pair": relmse_hit(b, a, hit),
               "all_mean": metrics.relmse(x, m), "hit_mean": relmse_hit(x, m, hit),
               "hit_fraction": float(hit.mean()), "ref_seconds": ra.seconds + rb.seconds}
        per_view.append(row)
        for k in acc:
            acc[k].append(row[k])
    mean = {k: float(np.mean(v)) for k, v in acc.items()}
    w, h = views[0].camera.width, views[0].camera.height
    return {
        "all_pixels": {**_noise_summary(mean["all_a"], mean["all_pair"]), "vs_second_ref": mean["all_b"],
                       "vs_mean_of_refs": mean["all_mean"]},
        "hit_pixels": {**_noise_summary(mean["hit_a"], mean["hit_pair"]), "vs_second_ref": mean["hit_b"],
                       "vs_mean_of_refs": mean["hit_mean"]},
        "width": int(w), "height": int(h), "spp": int(spp), "views": len(views), "per_view": per_view,
    }


def user_split_frames(scene, views, pt_spp: int, reference_spp: int, seeds: tuple[int, int],
                      cache_dir: str | None = None, poses: list | None = None, lights: list | None = None) -> list:
    """Per user-like configuration (light, camera, fov, and ``poses[k]`` of the declared movable
    objects: bench.user_poses): a ``pt_spp`` path-traced frame and a ``reference_spp`` pixel-centre
    reference (``render_reference``, independent seeds ``seeds[0] + k``, ``seeds[1] + k``), as
    [(pt, reference), ...]; they do not depend on the model, so several models can be scored on the
    same frames, and with ``cache_dir`` they are read from an earlier run's files
    (``rrf.scene.reference_cache``, keyed by the poses too). ``lights[k]`` (M, 3): a several-point-lights
    scene's movable lights (bench.user_poses.draw_lights), every light on in both renders."""
    from bench.user_poses import posed
    from rrf.scene.point_lights import lit_for_mitsuba
    from rrf.scene.reference_cache import cached_reference

    if reference_spp <= pt_spp:
        raise ValueError(f"bench.user_split.reference_spp ({reference_spp}) must exceed pt_spp ({pt_spp})")
    out = []
    before = np.array(scene.light_position, np.float64)
    try:
        for k, v in enumerate(views):
            scene.set_light(v.light)
            with posed(scene, poses[k] if poses else None), lit_for_mitsuba(scene, lights[k] if lights else v.light):
                out.append((cached_reference(scene, v.camera, int(pt_spp), int(seeds[0]) + k, cache_dir)[0],
                            cached_reference(scene, v.camera, int(reference_spp), int(seeds[1]) + k, cache_dir)[0]))
    finally:
        scene.set_light(before)
    return out


def user_split_errors(scene, model: ensemble.RRFModel, views, frames: list,
                      poses: list | None = None, lights: list | None = None) -> tuple[dict, list]:
    """The user-like split: per configuration the RRF frame (``render_frame``, at the configuration's
    ``poses[k]``, the frames' own) and the path-traced frame of ``frames`` (:func:`user_split_frames`),
    both scored against its reference: indirect relMSE and HDR-FLIP of the indirect channel (the
    targets), FLIP of the full frame beside them. Returns (record, images): images[k] = (rrf, pt,
    reference) indirect (H, W, 3) of configuration k. ``lights[k]``: as :func:`user_split_frames`."""
    from bench.user_poses import pose_record, posed
    from rrf.realtime.renderer import render_frame
    from rrf.scene.point_lights import frame_lights

    rows, images = [], []
    for k, (v, (pt, ref)) in enumerate(zip(views, frames)):
        pose = poses[k] if poses else None
        with posed(scene, pose):
            fr = render_frame(scene, model, v.camera, *frame_lights(scene, lights[k] if lights else v.light))
        rrf_full = fr.direct + fr.indirect
        for name, img in (("rrf", fr.indirect), ("pt", pt.indirect), ("reference", ref.indirect)):
            if not np.isfinite(img).all():
                raise RuntimeError(f"user-like configuration {k}: the {name} indirect image has non-finite pixels")
        rows.append({
            "config": k, "light": v.light.tolist(), "origin": np.asarray(v.camera.origin).tolist(),
            "target": np.asarray(v.camera.target).tolist(), "fov": float(v.camera.fov),
            **({"poses": pose_record(pose)} if pose else {}),
            **({"point_lights": np.asarray(lights[k]).tolist()} if lights else {}),
            "hit_fraction": float(fr.gbuffer.hit.mean()),
            "rrf_relmse": metrics.relmse(fr.indirect, ref.indirect), "pt_relmse": metrics.relmse(pt.indirect, ref.indirect),
            # the renderer's direct light (exact, or render.direct_spp / environment_spp samples of sampled lights) against the reference's
            "rrf_direct_relmse": metrics.relmse(fr.direct, ref.direct),
            "rrf_flip": metrics.flip(fr.indirect, ref.indirect), "pt_flip": metrics.flip(pt.indirect, ref.indirect),
            "rrf_flip_full": metrics.flip(rrf_full, ref.full), "pt_flip_full": metrics.flip(pt.full, ref.full),
            "reference_noise_est": reference_noise_estimate(metrics.relmse(pt.indirect, ref.indirect), pt.spp, ref.spp),
            "rrf_ms": float(fr.times_ms["total"]), "pt_seconds": float(pt.seconds), "reference_seconds": float(ref.seconds),
        })
        images.append((fr.indirect, pt.indirect, ref.indirect))
    return user_split_summary(rows, int(frames[0][0].spp), int(frames[0][1].spp)), images


def direct_noise(scene, views, frames: list, spps, poses: list | None = None, penumbra_spps=()) -> list[dict]:
    """Per sample count of ``spps``, given to both ``render.direct_spp`` (area lights) and
    ``render.environment_spp`` (environment and constant emitters), and, on a scene with a polygonal
    area light, per ``render.penumbra_spp`` of ``penumbra_spps`` besides the scene's own: the renderer's direct light
    (G-buffer and direct stages) of each user-like configuration (at its ``poses[k]``) against its
    reference's direct, relMSE mean and worst, and the direct stage's median ms (at the
    configurations' size). A scene with portals (rrf.scene.portals) is measured without them too,
    configuration by configuration in the same run (the same keys ending ``_no_portals``). The
    scene's own sample counts and portals are put back."""
    from bench.user_poses import posed
    from rrf.scene.gbuffer import direct_light, trace_gbuffer
    from rrf.scene.lights import has_polygon_lights

    keep, portals, out = (scene.direct_spp, scene.penumbra_spp, scene.environment_spp), scene.portals, []
    ways = {"": portals, **({"_no_portals": ()} if portals else {})}
    extra = sorted({int(p) for p in penumbra_spps} | {keep[1]}) if has_polygon_lights(scene.mi_scene) else [keep[1]]
    try:
        for spp, penumbra in [(s, p) for s in spps for p in extra]:
            scene.direct_spp, scene.penumbra_spp, scene.environment_spp = int(spp), penumbra, int(spp)
            err, ms = {w: [] for w in ways}, {w: [] for w in ways}
            for k, (v, (_, ref)) in enumerate(zip(views, frames)):
                with posed(scene, poses[k] if poses else None):
                    view = trace_gbuffer(scene, v.camera)
                    for w, way in ways.items():
                        scene.portals = way
                        direct_light(scene, view)  # its launch sizes compiled
                        t0 = time.perf_counter()
                        d = direct_light(scene, view)
                        ms[w].append(1e3 * (time.perf_counter() - t0))
                        err[w].append(metrics.relmse(d, ref.direct))
                    scene.portals = portals
            row = {"direct_spp": int(spp), "environment_spp": int(spp), "penumbra_spp": penumbra}
            for w in ways:
                row.update({f"relmse_mean{w}": float(np.mean(err[w])), f"relmse_worst{w}": float(np.max(err[w])),
                            f"direct_ms{w}": summarize(ms[w])})
            out.append(row)
    finally:
        (scene.direct_spp, scene.penumbra_spp, scene.environment_spp), scene.portals = keep, portals
    return out


def reference_noise_estimate(pt_relmse: float, pt_spp: int, reference_spp: int) -> float:
    """The reference's own share of the relMSE measured against it: both are unbiased path tracers of
    one scene, so pt_relmse ~ k / pt_spp + k / reference_spp and the reference's share is
    pt_relmse * pt_spp / (pt_spp + reference_spp). An RRF's measured relMSE holds the same share."""
    return float(pt_relmse) * pt_spp / float(pt_spp + reference_spp)


def user_split_summary(rows: list[dict], pt_spp: int, reference_spp: int) -> dict:
    """Mean and worst-configuration relMSE and FLIP of the RRF and the path tracer, and the targets:
    worst RRF relMSE <= worst PT relMSE (and per configuration), mean RRF FLIP <= 0.7 x PT's."""
    col = lambda k: np.array([r[k] for r in rows], np.float64)  # noqa: E731
    out = {"configs": len(rows), "pt_spp": pt_spp, "reference_spp": reference_spp, "per_config": rows}
    for k in ("rrf_relmse", "pt_relmse", "rrf_flip", "pt_flip", "rrf_flip_full", "pt_flip_full", "reference_noise_est",
              "rrf_direct_relmse"):
        if k not in rows[0]:
            continue  # rows recorded before the field existed
        out[k] = {"mean": float(col(k).mean()), "worst": float(col(k).max()), "worst_config": int(col(k).argmax())}
    out["configs_rrf_relmse_le_pt"] = int((col("rrf_relmse") <= col("pt_relmse")).sum())
    out["configs_rrf_flip_le_0.7pt"] = int((col("rrf_flip") <= 0.7 * col("pt_flip")).sum())
    out["relmse_target_met"] = bool(out["rrf_relmse"]["worst"] <= out["pt_relmse"]["worst"])
    out["worst_relmse_ratio"] = out["rrf_relmse"]["worst"] / max(out["pt_relmse"]["worst"], 1e-30)
    if "rrf_direct_relmse" in out:  # the direct light's noise beside the RRF's indirect error, per configuration
        out["configs_direct_le_rrf"] = int((col("rrf_direct_relmse") <= col("rrf_relmse")).sum())
    out["flip_ratio"] = out["rrf_flip"]["mean"] / max(out["pt_flip"]["mean"], 1e-30)
    out["flip_target_met"] = bool(out["flip_ratio"] <= 0.7)
    return out


def default_camera(scene, width: int, height: int) -> Camera:
    """The scene's default view at ``width`` x ``height`` pixels."""
    from rrf.scene.camera import make_camera

    d = scene.defaults
    return make_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov, width, height)


def resized_views(views, width: int, height: int):
    """The same test poses at another image size."""
    from rrf.scene.camera import make_camera

    out = []
    for v in views:
        c = v.camera
        out.append(v._replace(camera=make_camera(c.origin, c.target, c.up, c.fov, width, height)))
    return out


# ---------------------------------------------------------------------------- optimizer race
def leaf_problem(X: np.ndarray, Y: np.ndarray, attributes, depth: int, max_samples_per_leaf: int,
                 hidden: Sequence[int], overlap: float = 0.1, seed: int = 0) -> dict:
    """A fixed partition (uniform kd-tree of ``depth`` over the data's positions) with normalised,
    padded per-leaf training data and initial parameters, as fit_rrf prepares its leaves."""
    pos = X[:, :3]
    rlo, rhi = pos.min(0).astype(np.float64), pos.max(0).astype(np.float64)
    tree = partition.uniform_tree(rlo, rhi, depth)
    pad = 1e-6 * float(np.max(rhi - rlo)) + 1e-12
    floor = normalize.input_floor(X, attributes, rlo, rhi)
    out_floor = 1e-3 * float(np.std(Y)) + 1e-12
    llo, lhi = tree.leaf_boxes()
    D = X.shape[1]
    Xs, Ys, norms, inits = [], [], [], []
    key = jax.random.PRNGKey(seed)
    for l in range(tree.num_leaves):
        elo, ehi = partition.expand_boxes(llo[l], lhi[l], overlap, pad)
        idx = np.flatnonzero(partition.in_box(pos, elo, ehi))
        if len(idx) > max_samples_per_leaf:
            idx = np.sort(np.random.default_rng([seed, l]).choice(idx, max_samples_per_leaf, replace=False))
        c, s = normalize.leaf_input_norm(X[idx], elo, ehi, floor)
        om, os_ = normalize.leaf_output_norm(Y[idx], "standardize", out_floor)
        Xs.append(np.clip((X[idx] - c) * s, -normalize.DEFAULT_CLIP, normalize.DEFAULT_CLIP).astype(np.float32))
        Ys.append(((Y[idx] - om) / os_).astype(np.float32))
        norms.append((c, s, om, os_))
        inits.append(mlp.init(jax.random.fold_in(key, l), D, tuple(hidden)))
    data = train.pad_leaves(Xs, Ys)
    p0 = jax.tree_util.tree_map(lambda *a: jnp.asarray(np.stack(a)), *inits)
    c, s, om, os_ = (np.stack([n[i] for n in norms]).astype(np.float32) for i in range(4))
    return {"tree": tree, "data": data, "p0": p0, "norm": (c, s, om, os_), "attributes": tuple(attributes),
            "hidden": tuple(int(h) for h in hidden), "samples": int(data.count.sum())}


def _model_of(prob: dict, params) -> ensemble.RRFModel:
    c, s, om, os_ = prob["norm"]
    return ensemble.RRFModel(prob["tree"], params, c, s, om, os_, prob["attributes"], prob["hidden"],
                             float(normalize.DEFAULT_CLIP))


def _val_errors(prob, params, Xv, Yv) -> tuple[float, float]:
    pred = np.asarray(ensemble.predict_grouped(_model_of(prob, params), Xv))
    return metrics.relmse(pred, Yv), train.rel_l2(pred, Yv)


def _block(params):
    jax.tree_util.tree_map(lambda a: a.block_until_ready(), params)
    return params


def optimizer_curve(prob: dict, Xv, Yv, optimizer: str, total: int, chunk: int, lr: float = 1e-2,
                    seed: int = 0) -> list[dict]:
    """Validation relMSE / rel_l2 after every ``chunk`` Adam steps or LM iterations (``total`` in
    all), against cumulative training time (evaluation time excluded; compiled beforehand)."""
    data = prob["data"]
    L = data.W.shape[0]
    if optimizer == "adam":
        keys = jax.vmap(lambda n: jax.random.fold_in(jax.random.PRNGKey(seed), n))(jnp.arange(L))
        step = lambda st, n: train.adam_train(st, data, keys, steps=n, lr=lr)  # noqa: E731
        state = train.adam_init(prob["p0"])
    elif optimizer == "lm":
        step = lambda st, n: train.lm_train(st, data, iterations=n)  # noqa: E731
        state = train.lm_init(prob["p0"])
    else:
        raise ValueError(f"optimizer must be adam or lm, got {optimizer!r}")
    _block(step(state, 1).params)  # compile (the step count is traced: one compile for every chunk)
    e0 = _val_errors(prob, state.params, Xv, Yv)
    rows = [{"iterations": 0, "seconds": 0.0, "val_relmse": e0[0], "val_rel_l2": e0[1]}]
    done, elapsed = 0, 0.0
    while done < total:
        n = min(chunk, total - done)
        t0 = time.perf_counter()
        state = step(state, n)
        _block(state.params)
        elapsed += time.perf_counter() - t0
        done += n
        e = _val_errors(prob, state.params, Xv, Yv)
        rows.append({"iterations": done, "seconds": elapsed, "val_relmse": e[0], "val_rel_l2": e[1]})
        if optimizer == "lm" and not bool(np.any(np.asarray(state.active))):
            break  # every leaf has converged
    return rows


def time_to_error(curve: list[dict], target: float, key: str = "val_relmse") -> float | None:
    """First time (linear interpolation between checkpoints) a curve reaches ``target``; None if never."""
    prev = None
    for r in curve:
        if r[key] <= target:
            if prev is None:
                return r["seconds"]
            w = (prev[key] - target) / max(prev[key] - r[key], 1e-30)
            return prev["seconds"] + w * (r["seconds"] - prev["seconds"])
        prev = r
    return None
