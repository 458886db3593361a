"""Animated sequences: RRF I-frames every n-th frame, reprojected B-frames between, checked against
path-traced references (the main job, ``python -m experiments.animate``).

Frame f of F = m * n + 1 frames shows time u = f / (F - 1) of a ``Motion``. Frames f = 0, n, 2n, ...
are I-frames rendered by the RRF renderer (direct light + RRF indirect) with forward/backward flows
to their neighbouring I-frames; the n - 1 frames between are B-frames from rrf-independent
``reproject.interpolate``. Checked frames (:func:`reference_frames`) also get a path-traced reference
and an RRF render of their own (what rendering every frame with the RRF would show).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from frames import metrics
from frames.exr import FrameBuffers, write_frame
from report.figures import save_png
from report.ladder import time_at_error
from reproject.blend import COLOR_REJECTED, SILHOUETTE, SILHOUETTE_MIXED
from reproject.interpolate import BFrame, interpolate
from reproject.params import SearchParams
from rrf.scene.path_tracing import path_tracing_ladder
from rrf.scene.motion import Motion, State, apply_state, flows_between, object_pivot, state_at
from rrf.scene.point_lights import frame_lights, lit_for_mitsuba
from rrf.scene.frame_channels import split_channels
from rrf.scene.reference import Reference, render_reference
from rrf.realtime.renderer import (RenderedFrame, one_launch_refusal, render_frame, shade_subsets, subset_image, trace_subset,
                                   trace_subsets_at, warm_up)

if TYPE_CHECKING:
    from rrf.model.ensemble import RRFModel
    from rrf.scene.load import LoadedScene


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


#: Above this many re-rendered pixels per B-frame (mean over the interval's frames) the per-frame path
#: is the faster one: a ray of the one launch is traced against the static part and every moving
#: object and shaded per part, so its per-ray cost is higher while its fixed cost is one launch's
#: (measured crossovers near 4,000 pixels a frame back to back and 6,000 after a full render, on the
#: 2-core machine: docs/results/main-job.md).
ONE_LAUNCH_MAX_PIXELS = 4000


class RerenderFallback:
    """The B-frames' re-render of failed pixels, for ``reproject.interpolate(..., fallback=...)``.

    ``fallback(mask (H, W) bool, alpha) -> (H, W, 3)`` renders exactly the masked pixels with the RRF
    renderer at the B-frame's own state (time u_prev + alpha * (u_next - u_prev) of ``motion``:
    camera, light and object), so a failed pixel is shaded as an I-frame would shade it. ``many(masks,
    alphas)`` does so for several B-frames of an interval, all their rows through the rrf stage in
    one jitted run (``renderer.shade_subsets``, one fixed cost for all). Their rays: with
    ``one_launch`` (where the scene allows it, ``renderer.one_launch_refusal``, and the frames hold at
    most :data:`ONE_LAUNCH_MAX_PIXELS` each on average) every frame's in one Mitsuba launch with
    nothing moved (``renderer.trace_subsets_at``), else per frame, the scene moved to its state
    (``renderer.trace_subset``). A frame's cost is its own tracing (one launch: its share by pixels)
    plus the shared stage in proportion to its rows. ``calls`` (optional) collects one record per
    frame: alpha, pixels, stage times (ms)."""

    def __init__(self, scene, model, motion: Motion, pivot, u_prev: float, u_next: float, calls: list | None = None,
                 one_launch: bool = True):
        self.scene, self.model, self.motion, self.pivot = scene, model, motion, pivot
        self.u_prev, self.u_next, self.calls, self.one_launch = float(u_prev), float(u_next), calls, bool(one_launch)

    def _state(self, alpha: float) -> State:
        return state_at(self.motion, float(self.u_prev + alpha * (self.u_next - self.u_prev)), self.pivot)

    def _trace(self, mask: np.ndarray, alpha: float):
        t0 = time.perf_counter()
        st = self._state(alpha)
        apply_state(self.scene, st)
        t1 = time.perf_counter()
        pixels = np.flatnonzero(np.asarray(mask).reshape(-1))
        tr = trace_subset(self.scene, self.model, st.camera, *frame_lights(self.scene, st.light), pixels=pixels)
        t2 = time.perf_counter()
        tr.times_ms.update(move_ms=1e3 * (t1 - t0), subset_ms=1e3 * (t2 - t1))
        return tr, 1e3 * (t2 - t0)

    def _trace_together(self, masks: list, alphas: list) -> list | None:
        """Every frame's pixels in one launch: [(trace, its share of the ms)], None where refused."""
        t0 = time.perf_counter()
        if not self.one_launch:
            return None
        pixels = [np.flatnonzero(np.asarray(m).reshape(-1)) for m in masks]
        if sum(p.size for p in pixels) > ONE_LAUNCH_MAX_PIXELS * len(pixels):
            return None
        states = [(st.camera, st.light, st.poses) for st in map(self._state, alphas)]
        if one_launch_refusal(self.scene, states) is not None:
            return None
        traces, st = trace_subsets_at(self.scene, self.model, states, pixels)
        total = 1e3 * (time.perf_counter() - t0)
        n = np.array([p.size for p in pixels], np.float64)
        share = n / n.sum() if n.sum() > 0 else np.full(len(n), 1.0 / len(n))
        for tr, p in zip(traces, share):
            tr.times_ms.update(launch_ms=st["launch"] * p, inputs=st["inputs"] * p, frames_in_launch=len(traces))
        return [(tr, total * p) for tr, p in zip(traces, share)]

    def warm_up(self) -> None:
        """Compile the one launch's kernel (a spread of pixels at two of the interval's states), untimed."""
        H, W = self.motion.height, self.motion.width
        m = np.zeros(H * W, bool)
        m[:: max(1, H * W // 64)] = True
        self._trace_together([m, m], [0.25, 0.75])

    def __call__(self, mask: np.ndarray, alpha: float) -> np.ndarray:
        return self.many([mask], [alpha])[0][0]

    def many(self, masks: list, alphas: list) -> tuple[list, list]:
        traced = self._trace_together(masks, alphas) or [self._trace(m, a) for m, a in zip(masks, alphas)]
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
                      calls: list | None = None, one_launch: bool = True) -> RerenderFallback:
    """:class:`RerenderFallback` for the interval between I-frames at u_prev and u_next."""
    return RerenderFallback(scene, model, motion, pivot, u_prev, u_next, calls, one_launch)


class BFrameSettings(NamedTuple):
    """How the B-frames are made. ``search``: the shown B-frames' settings. ``rerender``: their failed
    pixels are re-rendered by the RRF renderer at the B-frame's own state (:func:`rerender_fallback`;
    its time is part of the B-frame's ``ms``), else reprojection's built-in fill. ``alt`` (optional):
    every interval's B-frames are made a second time with these settings, right after the shown ones
    and with the same fallback kind, timed and scored but not shown or written (the main job's fast mode).
    ``one_launch``: an interval's re-rendered pixels traced in one Mitsuba launch where the scene
    allows it (:class:`RerenderFallback`), else one per B-frame with the scene moved to it."""

    search: SearchParams
    rerender: bool = True
    alt: SearchParams | None = None
    one_launch: bool = True


class ReferenceChecks(NamedTuple):
    """Which frames are checked against path-traced references (every ``every``-th and the B-frames
    :func:`reference_frames` adds) and how: ``spp`` paths per pixel, frame f's seeded ``seed + 7919 * f``."""

    every: int
    spp: int
    seed: int = 0


class SequencePlan(NamedTuple):
    """The frames of a sequence: every frame's time u (``times``, (F,)), the I-frames (every n-th)
    and the checked frames."""

    n: int
    times: np.ndarray
    i_frames: list[int]
    reference_frames: list[int]

    @property
    def num_frames(self) -> int:
        return len(self.times)


def plan_sequence(frames: int, n: int, reference_every: int) -> SequencePlan:
    """The plan of a sequence of at least ``frames`` frames ending on an I-frame (:func:`frame_count`)."""
    F = frame_count(frames, n)
    return SequencePlan(n, np.linspace(0.0, 1.0, F), list(range(0, F, n)), reference_frames(F, n, reference_every))


@dataclass(frozen=True)
class SequenceSetup:
    """What every step of a sequence reads: the scene (moved to each frame's state in turn), the model,
    the motion and its object's pivot, the plan, the B-frame settings and the folder of frame files."""

    scene: LoadedScene
    model: RRFModel
    motion: Motion
    pivot: np.ndarray
    plan: SequencePlan
    bframes: BFrameSettings
    frames_dir: Path

    def state(self, f: int) -> State:
        """The scene state at frame ``f``."""
        return state_at(self.motion, float(self.plan.times[f]), self.pivot)


@dataclass
class Collected:
    """What a sequence keeps while it streams: one record per frame (metrics.json's ``frames``), and the
    checked frames' images, shown (``shown``) and from the fast mode's pass (``alt_shown``); every
    other frame's image is only its PNG."""

    records: list[dict]
    checked: frozenset
    shown: dict[int, np.ndarray] = field(default_factory=dict)
    alt_shown: dict[int, np.ndarray] = field(default_factory=dict)

    @classmethod
    def start(cls, plan: SequencePlan) -> Collected:
        recs = [dict(frame=f, u=float(plan.times[f]), kind="I" if f % plan.n == 0 else "B") for f in range(plan.num_frames)]
        return cls(recs, frozenset(plan.reference_frames))

    def record(self, f: int, fields: dict) -> None:
        """Add ``fields`` to frame ``f``'s record."""
        self.records[f].update(fields)

    def show(self, frames_dir: Path, f: int, rgb: np.ndarray) -> None:
        """Write frame ``f``'s shown image as its PNG; keep it if the frame is checked."""
        _png(frames_dir / f"frame_{f:04d}.png", rgb)
        if f in self.checked:
            self.shown[f] = rgb

    def keep_fast(self, f: int, rgb: np.ndarray) -> None:
        """Keep the fast mode's image of frame ``f`` if the frame is checked."""
        if f in self.checked:
            self.alt_shown[f] = rgb


class IFrame(NamedTuple):
    """An I-frame as an interval needs it: its scene state, every object's pose (K, 4, 4) and its render."""

    state: State
    poses: np.ndarray
    render: RenderedFrame


def _png(path: Path, rgb: np.ndarray) -> None:
    save_png(path, metrics.to_png_uint8(rgb))


def render_iframe(setup: SequenceSetup, f: int, kept: Collected) -> IFrame:
    """Move the scene to frame ``f`` and render it; records its ``ms`` and ``stages_ms``."""
    st = setup.state(f)
    poses = apply_state(setup.scene, st)
    fr = render_frame(setup.scene, setup.model, st.camera, *frame_lights(setup.scene, st.light))
    kept.record(f, dict(ms=fr.times_ms["total"], stages_ms=fr.times_ms))
    return IFrame(st, poses, fr)


def write_iframe(setup: SequenceSetup, f: int, iframe: IFrame, fwd, bwd, kept: Collected) -> None:
    """Frame ``f``'s EXR (radiance, depth and the flows to its neighbouring I-frames, None at the ends) and PNG."""
    fr = iframe.render
    write_frame(setup.frames_dir / f"frame_{f:04d}.exr", split_channels(fr.direct, fr.indirect, fr.gbuffer.depth, fwd, bwd))
    kept.show(setup.frames_dir, f, fr.rgb)


def interval_flows(prev: IFrame, nxt: IFrame, n: int) -> tuple[np.ndarray, np.ndarray, float]:
    """(forward flow of ``prev``, backward flow of ``nxt``, the flows' time per B-frame in ms)."""
    t0 = time.perf_counter()
    fwd, bwd = flows_between(prev.render.gbuffer, prev.state, prev.poses, nxt.render.gbuffer, nxt.state, nxt.poses)
    return fwd, bwd, 1e3 * (time.perf_counter() - t0) / max(n - 1, 1)


def bframe_fields(bf: BFrame, flow_ms: float) -> dict:
    """A shown B-frame's record fields. ``ms`` includes its share of the interval's flows (``flow_ms``)
    and its re-render of failed pixels (``fallback_ms``). ``fail_fraction``: no search converged (the
    ``fail`` channel); ``rerendered_fraction``: every pixel the fallback shaded, those and the pixels a
    rule rejected (the ``rejected`` channel): the blend's two colours disagreed (``color_tol`` > 0;
    ``color_rejected_fraction``) or an edge crossed the pixel between the I-frames (``silhouettes="reject"``;
    ``silhouette_fraction``; with "mix" such pixels are blended in time instead, ``silhouette_mixed_fraction``)."""
    return dict(ms=flow_ms + bf.ms, flow_ms=flow_ms, reproject_ms=bf.reproject_ms, fallback_ms=bf.fallback_ms,
                fail_fraction=float(np.mean(bf.unconverged)), rerendered_fraction=bf.fail_fraction, alpha=bf.alpha,
                color_rejected_fraction=float(np.mean(bf.source == COLOR_REJECTED)),
                silhouette_fraction=float(np.mean(bf.source == SILHOUETTE)),
                silhouette_mixed_fraction=float(np.mean(bf.source == SILHOUETTE_MIXED)))


def fast_bframe_fields(bf: BFrame, flow_ms: float) -> dict:
    """A B-frame's record fields from the fast mode's pass (``alt_*``)."""
    return dict(alt_ms=flow_ms + bf.ms, alt_fallback_ms=bf.fallback_ms, alt_rerendered_fraction=bf.fail_fraction,
                alt_silhouette_mixed_fraction=float(np.mean(bf.source == SILHOUETTE_MIXED)))


def interval_fallback(setup: SequenceSetup, a: int, b: int, calls: list | None = None):
    """A fresh fallback for one pass over the B-frames between I-frames a and b (``calls``: its records)."""
    if not setup.bframes.rerender:
        return "residual"
    times = setup.plan.times
    return rerender_fallback(setup.scene, setup.model, setup.motion, setup.pivot, float(times[a]), float(times[b]), calls,
                             setup.bframes.one_launch)


def fallback_stages(calls: list, alpha: float) -> dict:
    """A B-frame's re-render stage times (ms) from its fallback's records (``RerenderFallback.calls``):
    ``move_ms`` (the scene moved to its state), ``subset_ms`` (``renderer.trace_subset``: of it ``gbuffer``,
    ``direct``, ``inputs``), ``trace_ms`` (the two), ``shared_rrf_ms`` (its share of the interval's one rrf
    run), ``pixels``; traced in one launch with the interval's other frames instead of moving the scene,
    ``launch_ms`` (its share by pixels of that launch), ``inputs`` (of its model rows), ``trace_ms`` (its
    share of both) and ``frames_in_launch``; {} where it re-rendered nothing."""
    rec = next((c for c in calls if abs(c["alpha"] - alpha) < 1e-9), None)
    if rec is None:
        return {}
    st = rec["stages_ms"]
    keys = ("move_ms", "subset_ms", "gbuffer", "direct", "launch_ms", "inputs", "trace_ms", "shared_rrf_ms", "frames_in_launch")
    return {"pixels": rec["pixels"], **{k: int(st[k]) if k == "frames_in_launch" else float(st[k]) for k in keys if k in st}}


def render_interval(setup: SequenceSetup, a: int, b: int, cur: IFrame, bwd_in, kept: Collected, bar) -> tuple[IFrame, np.ndarray]:
    """I-frame b, the flows a <-> b, I-frame a written (``bwd_in``: its backward flow), the B-frames
    between made and written (then the fast mode's); returns (I-frame b, its backward flow)."""
    nxt = render_iframe(setup, b, kept)
    fwd, bwd, flow_ms = interval_flows(cur, nxt, setup.plan.n)
    write_iframe(setup, a, cur, fwd, bwd_in, kept)
    bar.update(1)
    # the kernel compiles in the first interval's untimed warm-up call; later intervals run once,
    # timed as a viewer would run them (no warm second run)
    first = a == setup.plan.i_frames[0]
    prev_buf = FrameBuffers(cur.render.rgb, cur.render.gbuffer.depth, fwd, None)
    next_buf = FrameBuffers(nxt.render.rgb, nxt.render.gbuffer.depth, None, bwd)
    n = setup.plan.n
    calls: list = []
    for bf in interpolate(prev_buf, next_buf, n, setup.bframes.search, fallback=interval_fallback(setup, a, b, calls),
                          warmup=first):
        f = a + bf.k
        kept.record(f, dict(bframe_fields(bf, flow_ms), fallback_stages_ms=fallback_stages(calls, bf.alpha)))
        write_frame(setup.frames_dir / f"frame_{f:04d}.exr", bf.frame_channels())
        kept.show(setup.frames_dir, f, bf.rgb)
        bar.update(1)
    if setup.bframes.alt is not None:
        for bf in interpolate(prev_buf, next_buf, n, setup.bframes.alt, fallback=interval_fallback(setup, a, b), warmup=first):
            kept.record(a + bf.k, fast_bframe_fields(bf, flow_ms))
            kept.keep_fast(a + bf.k, bf.rgb)
    return nxt, bwd


def stream_frames(setup: SequenceSetup, kept: Collected, progress: bool) -> None:
    """Every frame in display order, one I-frame interval at a time, as a viewer runs them (the next
    I-frame, the flows between the two, the B-frames between), written as they are made; the earlier
    I-frame is then dropped, so memory holds two I-frames whatever the sequence's length. Warm-up
    renders (full and one per subset bucket) and flows come first, so the timings exclude compilation."""
    from report.progress import progress as progress_bar

    s0 = state_at(setup.motion, 0.0, setup.pivot)
    apply_state(setup.scene, s0)
    warm_up(setup.scene, setup.model, s0.camera, *frame_lights(setup.scene, s0.light))
    bar = progress_bar(setup.plan.num_frames, "frames", "frame", progress)
    i_idx = setup.plan.i_frames
    if setup.bframes.rerender and len(i_idx) > 1:  # compile the re-render's one launch (rrf.scene.interval_trace)
        interval_fallback(setup, i_idx[0], i_idx[1]).warm_up()
    cur, bwd_in = render_iframe(setup, i_idx[0], kept), None  # bwd_in: the current I-frame's backward flow
    if len(i_idx) > 1:  # compile the flow kernel (rrf.scene.flow) before the timed flows
        flows_between(cur.render.gbuffer, cur.state, cur.poses, cur.render.gbuffer, cur.state, cur.poses)
    for a, b in zip(i_idx[:-1], i_idx[1:]):
        cur, bwd_in = render_interval(setup, a, b, cur, bwd_in, kept, bar)
    write_iframe(setup, i_idx[-1], cur, None, bwd_in, kept)
    bar.update(1)
    bar.close()


def check_frame(setup: SequenceSetup, f: int, checks: ReferenceChecks, kept: Collected) -> Reference:
    """Frame ``f``'s path-traced reference and every-frame RRF render (timed: ``rrf_ms``, ``rrf_stages_ms``),
    the errors of its shown image (and fast-mode image) and of that render against the reference; writes
    the reference's PNG and the shown image's relMSE map (``.npy``); returns the reference."""
    st = setup.state(f)
    apply_state(setup.scene, st)
    with lit_for_mitsuba(setup.scene, st.light):  # several point lights: every one on (rrf.scene.point_lights)
        ref = render_reference(setup.scene, st.camera, checks.spp, seed=checks.seed + 7919 * f)
    rrf_fr = render_frame(setup.scene, setup.model, st.camera, *frame_lights(setup.scene, st.light))
    rrf_every, shown = rrf_fr.rgb, kept.shown[f]
    kept.record(f, dict(rrf_ms=rrf_fr.times_ms["total"], rrf_stages_ms=rrf_fr.times_ms,
                        relmse=metrics.relmse(shown, ref.full), psnr=metrics.psnr(shown, ref.full), flip=metrics.flip(shown, ref.full),
                        rrf_relmse=metrics.relmse(rrf_every, ref.full), rrf_psnr=metrics.psnr(rrf_every, ref.full),
                        reference_s=ref.seconds))
    if f in kept.alt_shown:
        alt = kept.alt_shown[f]
        kept.record(f, dict(alt_relmse=metrics.relmse(alt, ref.full), alt_psnr=metrics.psnr(alt, ref.full)))
    _png(setup.frames_dir / f"reference_{f:04d}.png", ref.full)
    np.save(setup.frames_dir / f"relmse_map_{f:04d}.npy", metrics.relmse_map(shown, ref.full).astype(np.float32))
    return ref


def render_sequence(scene, model, motion: Motion, frames: int, n: int, out_dir, bframes: BFrameSettings,
                    checks: ReferenceChecks, progress: bool = True) -> dict:
    """Render, interpolate, write frames (``frames/frame_NNNN.exr`` and ``.png``) and check them against
    references; returns {frames: the per-frame records, num_frames, n, i_frames, reference_frames,
    shown: the checked frames' shown images, references: their references}.

    Memory holds two I-frames and the checked frames' images, whatever the sequence's length. A checked
    frame's every-frame RRF render is timed too: with the I-frames, these are the RRF renders of frames
    in motion the report's rates come from."""
    from report.progress import track

    out = Path(out_dir)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    plan = plan_sequence(frames, n, checks.every)
    setup = SequenceSetup(scene, model, motion, object_pivot(scene, motion.object_id), plan, bframes, out / "frames")
    kept = Collected.start(plan)
    stream_frames(setup, kept, progress)
    refs = {f: check_frame(setup, f, checks, kept)
            for f in track(plan.reference_frames, "references", "frame", progress)}
    apply_state(scene, state_at(motion, 0.0, setup.pivot))
    return {"frames": kept.records, "num_frames": plan.num_frames, "n": n, "i_frames": plan.i_frames,
            "reference_frames": plan.reference_frames, "shown": kept.shown, "references": refs}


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
