"""Animated sequences: RRF I-frames every n-th frame, reprojected B-frames between, checked against
path-traced references (the main job, ``python -m experiments.animate``).

Frame f of F = m * n + 1 frames shows time u = f / (F - 1) of a ``Motion``. Frames f = 0, n, 2n, ...
are I-frames rendered by the RRF renderer (direct light + RRF indirect) with forward/backward flows
to their neighbouring I-frames; the n - 1 frames between are B-frames from rrf-independent
``reproject.interpolate``. Every ``reference_every``-th frame also gets a path-traced reference and
an RRF render of its own (what rendering every frame with the RRF would show).
"""
from __future__ import annotations

import time

from pathlib import Path

import numpy as np

from frames import metrics
from frames.exr import FrameBuffers, write_frame

from report.figures import save_png
from report.ladder import time_at_error
from rrf.scene.path_tracing import path_tracing_ladder, reference_noise  # noqa: F401  (reference_noise: the sequence's report uses it)
from rrf.scene.motion import Motion, apply_state, flows_between, object_pivot, state_at
from rrf.scene.frame_channels import split_channels
from rrf.scene.reference import render_reference
from rrf.realtime.renderer import render_frame, shade_subsets, subset_image, trace_subset, warm_up


def frame_count(frames: int, n: int) -> int:
    """Smallest m * n + 1 >= frames (the sequence must end on an I-frame)."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if frames < 2:
        raise ValueError(f"animate.frames must be >= 2, got {frames}")
    m = max(1, int(np.ceil((frames - 1) / n)))
    return m * n + 1


def reference_frames(F: int, n: int, every: int) -> list[int]:
    """Frames checked against references: every ``every``-th frame and, after each, the B-frame
    half-way to the next I-frame, so both kinds are measured whatever ``every`` and ``n`` are."""
    every = max(1, int(every))
    picks = set(range(0, F, every))
    if n > 1:
        picks |= {f - f % n + n // 2 for f in range(0, F - 1, every)}
    return sorted(p for p in picks if 0 <= p < F)


def _png(path: Path, rgb: np.ndarray) -> None:
    save_png(path, metrics.to_png_uint8(rgb))


class RerenderFallback:
    """The B-frames' re-render of failed pixels, for ``reproject.interpolate(..., fallback=...)``.

    ``fallback(mask (H, W) bool, alpha) -> (H, W, 3)`` moves the scene to the B-frame's own state
    (time u_prev + alpha * (u_next - u_prev) of ``motion``: camera, light and object) and renders
    exactly the masked pixels with the RRF renderer (primary and shadow rays for those pixels only),
    so a failed pixel is shaded as an I-frame would shade it. ``many(masks, alphas)`` does the same
    for several B-frames of the interval: each frame's rays are traced at its own state, then all
    frames' rows go through the rrf stage in one jitted run (``renderer.shade_subsets``), which
    saves that stage's fixed cost per frame; the costs it reports split the call's time over the
    frames (each frame's own tracing, plus the shared stage in proportion to its rows). ``calls``
    (optional) collects one record per frame: alpha, pixels, and its stage times (ms)."""

    def __init__(self, scene, model, motion: Motion, pivot, u_prev: float, u_next: float, calls: list | None = None):
        self.scene, self.model, self.motion, self.pivot = scene, model, motion, pivot
        self.u_prev, self.u_next, self.calls = float(u_prev), float(u_next), calls

    def _trace(self, mask: np.ndarray, alpha: float):
        t0 = time.perf_counter()
        st = state_at(self.motion, float(self.u_prev + alpha * (self.u_next - self.u_prev)), self.pivot)
        apply_state(self.scene, st)
        pixels = np.flatnonzero(np.asarray(mask).reshape(-1))
        tr = trace_subset(self.scene, self.model, st.camera, st.light[None], pixels=pixels)
        return tr, 1e3 * (time.perf_counter() - t0)

    def __call__(self, mask: np.ndarray, alpha: float) -> np.ndarray:
        return self.many([mask], [alpha])[0][0]

    def many(self, masks: list, alphas: list) -> tuple[list, list]:
        traced = [self._trace(m, a) for m, a in zip(masks, alphas)]
        t0 = time.perf_counter()
        rows, st = shade_subsets(self.model, [t for t, _ in traced])
        shared = 1e3 * (time.perf_counter() - t0)
        n_rows = np.array([t.row.size for t, _ in traced], np.float64)
        part = n_rows / n_rows.sum() if n_rows.sum() > 0 else np.full(len(traced), 1.0 / len(traced))
        imgs, costs = [], []
        for (tr, own_ms), r, p, a in zip(traced, rows, part, alphas):
            imgs.append(subset_image(tr, tr.direct + r))
            costs.append(own_ms + shared * float(p))
            if self.calls is not None:
                self.calls.append({"alpha": float(a), "pixels": int(tr.pixels.size), "frames_in_call": len(traced),
                                   "stages_ms": {**tr.times_ms, "trace_ms": own_ms, "shared_rrf_ms": shared * float(p),
                                                 **{f"batch_{k}": v for k, v in st.items()}}})
        return imgs, costs


def rerender_fallback(scene, model, motion: Motion, pivot, u_prev: float, u_next: float,
                      calls: list | None = None) -> RerenderFallback:
    """:class:`RerenderFallback` for the interval between I-frames at u_prev and u_next."""
    return RerenderFallback(scene, model, motion, pivot, u_prev, u_next, calls)


def render_sequence(scene, model, motion: Motion, frames: int, n: int, out_dir, search_params, reference_every: int,
                    reference_spp: int, seed: int = 0, progress: bool = True, rerender: bool = True,
                    alt_params=None) -> dict:
    """Render, interpolate, write frames (EXR + PNG) and evaluate; returns the per-frame records.

    rerender: the B-frames' failed pixels are re-rendered by the RRF renderer at the B-frame's own
    state (:func:`rerender_fallback`; its time is part of the B-frame's ``ms`` and also reported as
    ``fallback_ms``; so is the B-frame's share of its interval's flow computation, ``flow_ms``); False keeps reprojection's built-in fill. ``fail_fraction`` counts the pixels where
    no search converged (the frames' ``fail`` channel, DESIGN.md); ``rerendered_fraction`` every pixel
    the fallback shaded: those, and the pixels a rule rejected (the ``rejected`` channel): the blend's two
    colours disagreed (``search_params.color_tol`` > 0; ``color_rejected_fraction``) or an edge crossed the
    pixel between the I-frames (``silhouettes="reject"``; ``silhouette_fraction``; with "mix" such pixels
    are blended in time instead, ``silhouette_mixed_fraction``, not re-rendered). A checked frame's every-frame RRF
    render is timed too (``rrf_ms``, ``rrf_stages_ms``): with the I-frames, these are the RRF renders
    of frames in motion the report's rates come from.

    alt_params (a second SearchParams, optional): every interval's B-frames are made a second time with
    it, right after the shown ones and with the same fallback kind (not shown, not written): each B-frame
    record gets ``alt_ms`` and, on checked frames, ``alt_relmse`` / ``alt_psnr`` (the main job's fast mode).

    Frames are made in display order, one I-frame interval at a time (the next I-frame, the flows, the
    B-frames between), and written as they are made (``frames/frame_NNNN.exr`` and ``.png``); memory
    holds two I-frames and the checked frames' images, whatever the sequence's length. The returned
    ``shown`` holds the checked frames' shown images only (every frame's is its PNG)."""
    from tqdm import tqdm

    from reproject.blend import COLOR_REJECTED, SILHOUETTE, SILHOUETTE_MIXED
    from reproject.interpolate import interpolate

    out = Path(out_dir)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    F = frame_count(frames, n)
    pivot = object_pivot(scene, motion.object_id)
    times = np.linspace(0.0, 1.0, F)
    i_idx = list(range(0, F, n))
    records = [dict(frame=f, u=float(times[f]), kind="I" if f % n == 0 else "B") for f in range(F)]
    ref_frames = reference_frames(F, n, reference_every)
    checked = set(ref_frames)
    shown: dict[int, np.ndarray] = {}  # the checked frames only (their metrics come after the sequence)
    alt_shown: dict[int, np.ndarray] = {}

    def show(f: int, rgb: np.ndarray) -> None:
        _png(out / "frames" / f"frame_{f:04d}.png", rgb)
        if f in checked:
            shown[f] = rgb

    def render_i(f: int):
        st = state_at(motion, float(times[f]), pivot)
        poses = apply_state(scene, st)
        fr = render_frame(scene, model, st.camera, st.light[None])
        records[f].update(ms=fr.times_ms["total"], stages_ms=fr.times_ms)
        return st, poses, fr

    def write_i(f: int, fr, fwd, bwd) -> None:
        write_frame(out / "frames" / f"frame_{f:04d}.exr", split_channels(fr.direct, fr.indirect, fr.gbuffer.depth, fwd, bwd))
        show(f, fr.rgb)

    # Frames in display order, one I-frame interval at a time, as a viewer runs them: the next I-frame,
    # the flows between the two, the B-frames between (written as they are made); then the earlier
    # I-frame is dropped, so memory holds two I-frames whatever the sequence's length. Warm-up renders
    # first (full and one per subset bucket), so the timings exclude compilation.
    def interval(a: int, b: int, cur, bwd_in):
        """I-frame b, the flows a <-> b, I-frame a written, the B-frames between: (I-frame b, its bwd flow)."""
        nxt = render_i(b)
        (sa, pa, fa), (sb, pb, fb) = cur, nxt
        t0 = time.perf_counter()
        fwd, bwd = flows_between(fa.gbuffer, sa, pa, fb.gbuffer, sb, pb)
        flow_share = 1e3 * (time.perf_counter() - t0) / max(n - 1, 1)  # the interval's flow time per B-frame
        write_i(a, fa, fwd, bwd_in)
        bar.update(1)
        # the kernel compiles in the first interval's untimed warm-up call; later intervals run once,
        # timed as a viewer would run them (no warm second run)
        first = a == i_idx[0]
        prev_buf = FrameBuffers(fa.rgb, fa.gbuffer.depth, fwd, None)
        next_buf = FrameBuffers(fb.rgb, fb.gbuffer.depth, None, bwd)
        fallback = lambda: (rerender_fallback(scene, model, motion, pivot, float(times[a]), float(times[b]))  # noqa: E731
                            if rerender else "residual")  # a fresh one per pass: the shown B-frames, then the fast mode's
        for bf in interpolate(prev_buf, next_buf, n, search_params, fallback=fallback(), warmup=first):
            f = a + bf.k
            records[f].update(ms=flow_share + bf.ms, flow_ms=flow_share, reproject_ms=bf.reproject_ms,
                              fallback_ms=bf.fallback_ms,
                              fail_fraction=float(np.mean(bf.unconverged)), rerendered_fraction=bf.fail_fraction, alpha=bf.alpha,
                              color_rejected_fraction=float(np.mean(bf.source == COLOR_REJECTED)),
                              silhouette_fraction=float(np.mean(bf.source == SILHOUETTE)),
                              silhouette_mixed_fraction=float(np.mean(bf.source == SILHOUETTE_MIXED)))
            write_frame(out / "frames" / f"frame_{f:04d}.exr", bf.frame_channels())  # fail: no search converged; rejected: a rule's re-render
            show(f, bf.rgb)
            bar.update(1)
        if alt_params is not None:
            for bf in interpolate(prev_buf, next_buf, n, alt_params, fallback=fallback(), warmup=first):
                f = a + bf.k
                records[f].update(alt_ms=flow_share + bf.ms, alt_fallback_ms=bf.fallback_ms, alt_rerendered_fraction=bf.fail_fraction,
                                  alt_silhouette_mixed_fraction=float(np.mean(bf.source == SILHOUETTE_MIXED)))
                if f in checked:
                    alt_shown[f] = bf.rgb
        return nxt, bwd

    s0 = state_at(motion, 0.0, pivot)
    apply_state(scene, s0)
    warm_up(scene, model, s0.camera, s0.light[None])
    bar = tqdm(total=F, desc="frames", unit="frame", disable=not progress)
    cur, bwd_in = render_i(i_idx[0]), None  # bwd_in: the current I-frame's backward flow (to the one before)
    if len(i_idx) > 1:  # compile the flow kernel (rrf.scene.flow) before the timed flows
        flows_between(cur[2].gbuffer, cur[0], cur[1], cur[2].gbuffer, cur[0], cur[1])
    for a, b in zip(i_idx[:-1], i_idx[1:]):
        cur, bwd_in = interval(a, b, cur, bwd_in)
    write_i(i_idx[-1], cur[2], None, bwd_in)
    bar.update(1)
    bar.close()
    del cur, bwd_in

    # References and every-frame RRF renders for a subset of frames.
    refs = {}
    for f in tqdm(ref_frames, desc="references", unit="frame", disable=not progress):
        st = state_at(motion, float(times[f]), pivot)
        apply_state(scene, st)
        ref = render_reference(scene, st.camera, reference_spp, seed=seed + 7919 * f)
        rrf_fr = render_frame(scene, model, st.camera, st.light[None])
        rrf_every = rrf_fr.rgb
        refs[f] = ref
        r = records[f]
        r.update(rrf_ms=rrf_fr.times_ms["total"], rrf_stages_ms=rrf_fr.times_ms,
            relmse=metrics.relmse(shown[f], ref.full), psnr=metrics.psnr(shown[f], ref.full), flip=metrics.flip(shown[f], ref.full),
            rrf_relmse=metrics.relmse(rrf_every, ref.full), rrf_psnr=metrics.psnr(rrf_every, ref.full),
            reference_s=ref.seconds,
        )
        if f in alt_shown:
            r.update(alt_relmse=metrics.relmse(alt_shown[f], ref.full), alt_psnr=metrics.psnr(alt_shown[f], ref.full))
        _png(out / "frames" / f"reference_{f:04d}.png", ref.full)
        np.save(out / "frames" / f"relmse_map_{f:04d}.npy", metrics.relmse_map(shown[f], ref.full).astype(np.float32))
    apply_state(scene, state_at(motion, 0.0, pivot))
    return {"frames": records, "num_frames": F, "n": n, "i_frames": i_idx, "reference_frames": ref_frames,
            "shown": shown, "references": refs}


def equal_error_path_tracing(scene, cam, target_relmse: float, reference: np.ndarray, seed: int = 1,
                             spps=(1, 2, 4, 8, 16, 32, 64, 128), repeats: int = 3) -> dict:
    """Time Mitsuba needs to reach ``target_relmse`` against ``reference`` (an independent high-spp
    render): the path-tracing ladder (``rrf.scene.path_tracing.path_tracing_ladder``, stopped below the target),
    then log-log interpolation at the target (``report.ladder.time_at_error``; beyond the ladder's
    top extrapolated with relMSE ~ 1/spp, ``reached`` false)."""
    rows = path_tracing_ladder(scene, cam, reference, spps, repeats, seed, stop_below=target_relmse)
    at = time_at_error(rows, target_relmse, extrapolate_below=False)
    ladder = [{"spp": r["spp"], "seconds": r["seconds"]["median"], "seconds_min": r["seconds"]["min"],
               "seconds_max": r["seconds"]["max"], "relmse": r["relmse"]} for r in rows]
    return {"ladder": ladder, "seconds_at_target": at["seconds"], "reached": at["how"] != "extrapolated above the ladder",
            "target_relmse": float(target_relmse)}
