"""The methods of one case against its ground truth: search settings from config, the method list,
the initialisation variants and the rows of one case (one per method and B-frame).

Methods, in one harness (``reproject.evaluate.method_outputs``): the bidirectional method
(``reproject.interpolate``), the same with ``SearchParams(fill="farther")``, and every baseline of
``reproject.baselines`` (reverse reprojection, forward splatting, cross-fade, ffmpeg minterpolate,
skipped when no ffmpeg is found). ms per B-frame: median of ``bench.repeats`` runs after a warm-up,
min and max beside it.
"""
from __future__ import annotations

import itertools
import sys

import numpy as np

from bench.reproject.masks import border_mask
from bench.reproject.metrics import frame_metrics
from frames.timing import flat_summary
from report.provenance import plain
from reproject.evaluate import METHODS as EVALUATE_METHODS, VARIANTS, method_outputs

METHODS = EVALUATE_METHODS + VARIANTS
INIT_FLAGS = ("plain", "dual", "latest")


def search_params(reproject_cfg, **override):
    """(SearchParams, fallback name) of a ``reproject`` config section, fields in ``override`` replaced."""
    from reproject.params import SearchParams
    from reproject.run import params_from_config

    kwargs, fallback = params_from_config(plain(reproject_cfg))
    kwargs.update(override)
    return SearchParams(**kwargs), fallback


def init_variants() -> dict:
    """Every on/off combination of the three seeds (at least one on): name -> SearchParams kwargs."""
    out = {}
    for bits in itertools.product((True, False), repeat=3):
        if not any(bits):
            continue
        name = "+".join(f for f, b in zip(INIT_FLAGS, bits) if b)
        out[name] = dict(zip(INIT_FLAGS, bits))
    return out


def bench_methods(b) -> list[str]:
    """``bench.methods``, checked; minterpolate dropped when ``bench.ffmpeg`` is off or no ffmpeg is found."""
    ms = [m for m in b.methods]
    bad = sorted(set(ms) - set(METHODS))
    if bad:
        raise ValueError(f"bench.methods: unknown {bad}; choose from {', '.join(METHODS)}")
    if not b.ffmpeg:
        ms = [m for m in ms if m != "minterpolate"]
    elif "minterpolate" in ms:
        from reproject.baselines import FFmpegUnavailable, ffmpeg_exe

        try:
            ffmpeg_exe()
        except FFmpegUnavailable as exc:
            print(f"minterpolate skipped: {exc}", file=sys.stderr)
            ms = [m for m in ms if m != "minterpolate"]
    return ms


def evaluate_case(frames, n: int, params, methods, repeats: int, with_flip: bool, meta: dict,
                  keep_images: bool = False):
    """Rows (one per method and k) of one case (``ground_truth.CaseFrames``); with ``keep_images``
    also the method outputs. The border band is as wide as the max displacement + 1 px."""
    out = method_outputs(frames.prev, frames.next, n, params, methods, repeats)
    H, W = frames.prev.depth.shape
    band = int(np.ceil(frames.flow["max_px"])) + 1
    border = border_mask(H, W, band)
    rows = []
    for m, per_k in out.items():
        for k, f in enumerate(per_k, start=1):
            gt = frames.gts[n][k - 1]
            rows.append({**meta, "n": int(n), "method": m, "k": k, "alpha": k / n, "border_band_px": band,
                         **frame_metrics(f["rgb"], gt, f["fail"], frames.edges[n][k - 1], border, with_flip),
                         **flat_summary(f["ms"], "ms")})
    return (rows, out) if keep_images else rows
