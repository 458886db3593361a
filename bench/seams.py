"""The seam figure: how much the RRF's indirect light jumps across kd-tree leaf boundaries, against
the path-traced reference's own jump at the same pixel pairs; with and without leaf blending.

Boundary pairs: horizontally or vertically adjacent pixels (p, q), both hit, on the same object,
whose leaves (``partition.lookup`` of their positions) differ. Per image x (H, W, 3) the jump is
d_x = x[p] - x[q] per pair and channel. Figures (mean over pairs and channels):

- ``mean_abs``: mean |d_x| (the brief's mean absolute jump);
- ``rms``: sqrt(mean d_x^2).

The reference's jump holds its true gradient and Monte Carlo noise. With two independent references
a, b at the same spp, m = (a + b) / 2 and d_a - d_b = difference of pure noise, so
E[d_m^2] = d_true^2 + E[(d_a - d_b)^2] / 4: ``ref_rms_denoised`` = sqrt(max(mean d_m^2 -
mean (d_a - d_b)^2 / 4, 0)) estimates the noise-free reference's rms jump (``ratio_range``: the
ratio at +-2 standard errors of that estimate, which is wide where the references' noise dwarfs the
true jump: raise their spp). The seam ratio is the RRF's rms jump over it (target <= 1.5); the
ratio against the noisy mean reference is reported too
(optimistic: the noise inflates its denominator).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from report.figures import save_png
from frames.metrics import to_png_uint8


def boundary_pairs(leaf: np.ndarray, hit: np.ndarray, object_id: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(p, q) flat indices of adjacent pixel pairs on both sides of a leaf boundary; leaf, hit,
    object_id (H, W)."""
    H, W = leaf.shape
    idx = np.arange(H * W).reshape(H, W)
    ps, qs = [], []
    for a, b in ((np.s_[:, :-1], np.s_[:, 1:]), (np.s_[:-1, :], np.s_[1:, :])):
        ok = hit[a] & hit[b] & (leaf[a] != leaf[b])
        if object_id is not None:
            ok &= object_id[a] == object_id[b]
        ps.append(idx[a][ok])
        qs.append(idx[b][ok])
    return np.concatenate(ps), np.concatenate(qs)


def _jumps(img: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    x = np.asarray(img, np.float64).reshape(-1, 3)
    return x[p] - x[q]


def seam_figure(pred: np.ndarray, ref_a: np.ndarray, ref_b: np.ndarray, p: np.ndarray, q: np.ndarray) -> dict:
    """Jump figures of ``pred`` and of the references (module docstring) at the pairs (p, q)."""
    if p.size == 0:
        raise ValueError("seam figure: no leaf-boundary pixel pairs in this frame")
    dp, da, db = _jumps(pred, p, q), _jumps(ref_a, p, q), _jumps(ref_b, p, q)
    dm = 0.5 * (da + db)
    noise = np.mean((da - db) ** 2) / 4.0
    z = (dm ** 2 - (da - db) ** 2 / 4.0).ravel()  # unbiased per-sample estimates of the true squared jump
    se = float(np.std(z) / np.sqrt(z.size))
    ref_rms = float(np.sqrt(max(np.mean(z), 0.0)))
    rms = float(np.sqrt(np.mean(dp ** 2)))
    lo_hi = [float(np.sqrt(max(np.mean(z) + k * se, 0.0))) for k in (-2.0, 2.0)]
    return {"pairs": int(p.size), "mean_abs": float(np.mean(np.abs(dp))), "rms": rms,
            "ref_mean_abs": float(np.mean(np.abs(dm))), "ref_rms_noisy": float(np.sqrt(np.mean(dm ** 2))),
            "ref_rms_denoised": ref_rms, "ref_noise_rms": float(np.sqrt(noise)),
            "ratio": rms / ref_rms if ref_rms > 0 else float("inf"),
            # +-2 standard errors of the denoised reference jump, as a ratio range
            "ratio_range": [rms / lo_hi[1] if lo_hi[1] > 0 else float("inf"),
                            rms / lo_hi[0] if lo_hi[0] > 0 else float("inf")],
            "ratio_vs_noisy": rms / float(np.sqrt(np.mean(dm ** 2)))}


def error_maps(path: str | Path, unblended: np.ndarray, blended: np.ndarray, ref: np.ndarray,
               exposure: float = 3.0) -> str:
    """One PNG: top row indirect at ``exposure`` (unblended | blended | reference), bottom row
    |error| against the reference at the same exposure (unblended | blended | 0)."""
    top = [exposure * np.asarray(x, np.float32) for x in (unblended, blended, ref)]
    err = [exposure * np.abs(np.asarray(x, np.float32) - ref) for x in (unblended, blended)]
    bottom = err + [np.zeros_like(top[0])]
    img = np.concatenate([np.concatenate(top, axis=1), np.concatenate(bottom, axis=1)], axis=0)
    return save_png(path, to_png_uint8(img))


def scene_seams(scene, model, view, spp: int, seeds: tuple[int, int], figure_path: str | Path | None = None,
                width: float = 1.0, cache_dir: str | None = None) -> dict:
    """The seam figure of one (light, camera) view of ``scene`` with and without blending, two
    independent ``spp`` references, and the error-map PNG at ``figure_path``. Also the fraction of
    hit pixels that blend and the (point, leaf) pairs evaluated per hit pixel."""
    from rrf.model import ensemble, partition
    from rrf.realtime.renderer import render_frame
    from rrf.scene.reference_cache import cached_reference

    frames = {"unblended": render_frame(scene, model, view.camera, view.light[None], blend=0.0),
              "blended": render_frame(scene, model, view.camera, view.light[None], blend=width)}
    before = np.array(scene.light_position, np.float64)
    scene.set_light(view.light)
    try:
        ra = cached_reference(scene, view.camera, spp, seeds[0], cache_dir)[0]
        rb = cached_reference(scene, view.camera, spp, seeds[1], cache_dir)[0]
    finally:
        scene.set_light(before)
    g = frames["unblended"].gbuffer
    hit = g.hit
    pos = g.position.reshape(-1, 3)
    pairs = partition.blend_lookup(model.tree, ensemble.model_blend_table(model, width), pos,
                                   rows=np.flatnonzero(hit.reshape(-1)))
    leaf = pairs.leaf.reshape(hit.shape)
    per_px = np.bincount(pairs.row, minlength=hit.size)[hit.reshape(-1)]
    p, q = boundary_pairs(leaf, hit, g.object_id)
    out = {"spp": int(spp), "width": int(view.camera.width), "height": int(view.camera.height),
           "blend_width": float(width), "overlap": float(model.overlap),
           "blend_fraction": float(np.mean(per_px > 1)), "pairs_per_pixel": float(np.mean(per_px))}
    for k, fr in frames.items():
        out[k] = seam_figure(fr.indirect, ra.indirect, rb.indirect, p, q)
    if figure_path is not None:
        out["figure"] = error_maps(figure_path, frames["unblended"].indirect, frames["blended"].indirect,
                                   0.5 * (ra.indirect + rb.indirect))
    return out


def seams_table(rows: dict) -> str:
    """Markdown table of {scene: scene_seams(...)}."""
    lines = ["| scene | boundary pairs | blend px | pairs/px | rms jump unblended | blended | reference "
             "(denoised) | ratio unblended | ratio blended (target <= 1.5) |", "|---|" + "---:|" * 8]
    for name, r in rows.items():
        lines.append(f"| {name} | {r['unblended']['pairs']} | {r['blend_fraction']:.2f} | {r['pairs_per_pixel']:.2f} | "
                     f"{r['unblended']['rms']:.4f} | {r['blended']['rms']:.4f} | {r['blended']['ref_rms_denoised']:.4f} | "
                     f"{r['unblended']['ratio']:.2f} | {r['blended']['ratio']:.2f} |")
    return "\n".join(lines)


def bench_seams(scene, model, views, spp: int, seed: int, log, name: str, out_dir: Path | None,
                cache_dir: str | None = None) -> dict:
    """experiments.bench_rrf's seam figure on one scene: :func:`scene_seams` at the first of
    ``views`` (the user-like split's first configuration), two references at ``spp`` (kept in
    ``cache_dir`` when given), the error maps as ``seams_<name>.png`` in ``out_dir``."""
    log(f"[{name}] seam figure: {views[0].camera.width}x{views[0].camera.height}, two references at {spp} spp")
    fig = None if out_dir is None else Path(out_dir) / f"seams_{name}.png"
    return scene_seams(scene, model, views[0], int(spp), (int(seed), int(seed) + 7919), fig, cache_dir=cache_dir)


def seams_line(name: str, s: dict, target: float = 1.5) -> str:
    """One sentence of the seam figure for the benchmark's target summary."""
    b, u = s["blended"], s["unblended"]
    return (f"{name}: seam figure (rms jump of the indirect light across {b['pairs']} leaf-boundary pixel pairs over "
            f"the {s['spp']}-spp reference's noise-corrected jump {b['ref_rms_denoised']:.4g}; its noise "
            f"{b['ref_noise_rms']:.4g}) blended {b['ratio']:.2f} (+-2 s.e.: {b['ratio_range'][0]:.2f}-{b['ratio_range'][1]:.2f}), "
            f"unblended {u['ratio']:.2f} (target <= {target:g}: "
            f"{'met' if b['ratio'] <= target else 'NOT met'}); {100 * s['blend_fraction']:.0f} % of hit pixels blend, "
            f"{s['pairs_per_pixel']:.2f} (point, leaf) pairs per pixel.")
