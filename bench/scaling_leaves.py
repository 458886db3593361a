"""bench_scaling's ``leaves`` cost: training and rendering with thousands of leaves.

Two series families, each against the leaf count L of ``scaling.leaf_counts`` (powers of two):

- the adaptive fit (``rrf.model.ensemble.fit_rrf``) on synthetic data, no Mitsuba: L x
  ``scaling.leaf_samples`` training samples uniform in the unit cube (a smooth RGB function of
  position and normal), an error threshold no leaf meets and no noise rule, so every round splits
  every leaf and the fit ends at exactly L leaves after log2 L + 1 rounds. ``fit_round_per_leaf``:
  the wall time of the round that trains the L leaves, per leaf (with its parts ``prepare``,
  ``train``, ``eval``, ``split`` per leaf); ``fit_per_leaf``: the whole fit per leaf trained. Each
  L is fitted once to compile (every round's shapes) and then ``render.repeats`` times, median,
  min and max; the memory rows give the process's peak resident set after L's fits, the
  parameters' bytes and the fit's own estimate (``leaf_cap.bytes_per_leaf``) of what a leaf takes;
- the real-time frame (``rrf.realtime.renderer.render_frame``) at ``scaling.leaf_frame_size`` in
  motion with a synthetic model of L leaves (``bench.scaling.synthetic_model``): series
  ``traversal``, ``rrf``, ``total``, and ``compiles``, the XLA compilations counted during the timed
  frames (0: no recompiles once a model and frame size have been seen).
"""
from __future__ import annotations

import resource
import time
from typing import Callable, NamedTuple

import numpy as np

from report.summary import summarize

ATTRIBUTES = ("position", "normal")
BACKEND_COMPILE_EVENT = "/jax/core/compile/backend_compile_duration"  # jax._src.dispatch's event name


def synthetic_fit_data(num_leaves: int, samples_per_leaf: int, seed: int = 0):
    """(X, Y, Xv, Yv): training (L x samples_per_leaf) and validation (L x 16) samples uniform in
    the unit cube, inputs ``ATTRIBUTES``, targets a smooth positive RGB function of them."""
    rng = np.random.default_rng(seed)

    def draw(n):
        pos = rng.uniform(0.0, 1.0, (n, 3))
        nrm = rng.normal(size=(n, 3))
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        y = 0.5 + 0.3 * np.sin(7.0 * pos) * (0.8 + 0.2 * nrm[:, [2]])
        return np.concatenate([pos, nrm], 1).astype(np.float32), y.astype(np.float32)

    X, Y = draw(int(num_leaves) * int(samples_per_leaf))
    Xv, Yv = draw(int(num_leaves) * 16)
    return X, Y, Xv, Yv


def fit_to_leaves(num_leaves: int, sc, seed: int = 0) -> dict:
    """One adaptive fit of the synthetic data to exactly ``num_leaves`` leaves; its report."""
    from rrf.model import ensemble

    L = int(num_leaves)
    if L < 1 or L & (L - 1):
        raise ValueError(f"scaling.leaf_counts must be powers of two (every round splits every leaf), got {L}")
    X, Y, Xv, Yv = synthetic_fit_data(L, int(sc.leaf_samples), seed)
    n = int(sc.leaf_samples)
    _, rep = ensemble.fit_rrf(X, Y, Xv, Yv, [(a, 3) for a in ATTRIBUTES], hidden=tuple(int(h) for h in sc.hidden),
                              optimizer="adam", adam_steps=int(sc.leaf_steps), error_threshold=1e-12, max_leaves=L,
                              max_depth=None, min_samples=2, max_samples_per_leaf=2 * n, relative_floor=0.3,
                              relative_channels=True, bounds=([0.0] * 3, [1.0] * 3), seed=seed, progress=False,
                              return_report=True)
    if rep["num_leaves"] != L:
        raise RuntimeError(f"the synthetic fit ended at {rep['num_leaves']} leaves, not {L}")
    return rep


PARTS = ("prepare_s", "train_s", "eval_s", "split_s")


def _fit_times(rep: dict) -> dict:
    """ms per leaf: the final round's wall time and parts, and the whole fit's per leaf trained."""
    last = rep["rounds"][-1]
    out = {"fit_round_per_leaf": 1e3 * last["round_s"] / last["trained"]}
    out.update({p[:-2]: 1e3 * last[p] / last["trained"] for p in PARTS})
    trained = sum(r["trained"] for r in rep["rounds"])
    out["fit_per_leaf"] = 1e3 * sum(r["round_s"] for r in rep["rounds"]) / trained
    return out


def sweep_leaf_fit(sc, repeats: int, seed: int, log) -> tuple[list[dict], list[dict]]:
    """(rows, memory): the fit series (module doc), one block of fits per leaf count, ascending, and
    per count the memory record."""
    from rrf.model import mlp
    from rrf.model.ensemble import leaf_cap

    rows, memory = [], []
    hidden = tuple(int(h) for h in sc.hidden)
    for L in sorted(int(v) for v in sc.leaf_counts):
        t0 = time.perf_counter()
        fit_to_leaves(L, sc, seed)  # compiles every round's shapes
        runs = [_fit_times(fit_to_leaves(L, sc, seed)) for _ in range(int(repeats))]
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
        base = {"x": L, "num_partitions": L, "samples_per_leaf": int(sc.leaf_samples), "steps": int(sc.leaf_steps)}
        for s in runs[0]:
            rows.append(dict(base, series=s, ms=summarize([r[s] for r in runs])))
        est = leaf_cap.bytes_per_leaf(len(ATTRIBUTES) * 3, hidden, 2 * int(sc.leaf_samples), 0)["total"]
        memory.append(dict(base, peak_rss_bytes=int(peak), estimate_bytes=int(est * L),
                         param_bytes=int(4 * L * mlp.num_params(len(ATTRIBUTES) * 3, hidden)),
                         device_peak_bytes=_device_peak()))
        med = np.median([r["fit_round_per_leaf"] for r in runs])
        log(f"leaves {L}: fit round {med:.2f} ms per leaf, peak RSS {peak / 2**20:.0f} MiB "
            f"({time.perf_counter() - t0:.0f} s)")
    return rows, memory


def _device_peak():
    """The first JAX device's peak bytes in use, where the backend reports it (not on the CPU)."""
    import jax

    stats = jax.devices()[0].memory_stats() or {}
    return stats.get("peak_bytes_in_use")


class CompileCounter:
    """Counts XLA backend compilations while active (``with CompileCounter() as c: ...; c.count``)."""

    def __init__(self):
        self.count = 0

    def _on_event(self, event, duration, **_):
        if event == BACKEND_COMPILE_EVENT:
            self.count += 1

    def __enter__(self):
        import jax.monitoring

        jax.monitoring.register_event_duration_secs_listener(self._on_event)
        return self

    def __exit__(self, *exc):
        import jax.monitoring

        jax.monitoring.unregister_event_duration_listener(self._on_event)
        return False


def sweep_leaf_frames(scene, sc, repeats: int, log, frames) -> tuple[list[dict], dict]:
    """(rows, compiles): the frame series (module doc), frames in motion at ``scaling.leaf_frame_size``
    for each leaf count, warmed once per count, then ``repeats`` interleaved rounds, and the
    compilations counted during those. ``frames``: bench.scaling's frame tools (:class:`FrameTools`)."""
    from bench.rrf import default_camera
    from report.timing import interleaved

    S = int(sc.leaf_frame_size)
    cam = default_camera(scene, S, S)
    light = np.asarray(scene.defaults.light, np.float64)[None]
    models = {int(L): frames.synthetic_model(*scene.bbox, int(L), sc.hidden, sc.attributes, seed=int(L))
              for L in sc.leaf_counts}
    tasks = frames.frame_tasks(scene, {L: (m, cam, light) for L, m in models.items()}, repeats)
    for run in tasks.values():  # the warm-up of interleaved, before the counting starts
        run(-1)
    with CompileCounter() as counter:
        # the warm-up ran above: interleaved's own warm-up round (r = -1) is skipped
        res = interleaved({k: (lambda f: lambda r: None if r < 0 else f(r))(f) for k, f in tasks.items()}, repeats)
    extras = {L: {"x": L, "num_partitions": L, "width": S, "height": S, "model_bytes": int(m.model_bytes)}
              for L, m in models.items()}
    rows = frames.frame_rows(res, extras, ("traversal", "rrf", "total"))
    compiles = {"count": counter.count, "frames": repeats * len(models), "width": S, "height": S}
    for r in rows:
        if r["series"] == "rrf":
            log(f"leaves {r['x']} at {S}x{S}: traversal + rrf in motion, rrf {r['ms']['median']:.1f} ms")
    log(f"compilations during the {repeats * len(models)} timed frames: {counter.count}")
    return rows, compiles


class FrameTools(NamedTuple):
    """bench.scaling's synthetic models and frame timing, handed in (bench.scaling imports this module)."""

    synthetic_model: Callable
    frame_tasks: Callable
    frame_rows: Callable


def sweep_leaves(scene, sc, repeats: int, seed: int, log, frames: FrameTools) -> tuple[list[dict], dict]:
    """(rows, extra): both families' rows; extra = {memory: per leaf count, compiles: of the frames}."""
    fit_rows, memory = sweep_leaf_fit(sc, repeats, seed, log)
    frame_rows, compiles = sweep_leaf_frames(scene, sc, repeats, log, frames)
    return fit_rows + frame_rows, {"memory": memory, "compiles": compiles}