"""Per-B-frame metrics of the reprojection benchmark: PSNR, FLIP, relMSE and fail fraction over the
frame, and the diagnostics that separate aliased edges and the screen border from the rest."""
from __future__ import annotations

import numpy as np


def masked_psnr(x, ref, mask) -> float | None:
    """PSNR (dB, sRGB clamped, as frames.metrics.psnr) over the pixels where ``mask`` is True."""
    from frames.metrics import srgb_encode

    if not mask.any():
        return None
    se = ((srgb_encode(x) - srgb_encode(ref)) ** 2).mean(-1)
    mse = float(se[mask].mean())
    return 100.0 if mse <= 1e-10 else float(-10.0 * np.log10(mse))


def frame_metrics(rgb, gt, fail, edges, border, with_flip: bool) -> dict:
    """Full-frame PSNR / FLIP / relMSE / fail fraction, and the diagnostics: PSNR off geometric edges
    (``edges``), PSNR inside (off edges and off the screen-border band ``border``), and the shares of
    the squared sRGB error on edges and on the border band."""
    from frames.metrics import flip, psnr, relmse, srgb_encode

    rgb = np.asarray(rgb, np.float32)
    se = ((srgb_encode(rgb) - srgb_encode(gt)) ** 2).mean(-1)
    tot = float(se.sum())
    inner = ~edges & ~border
    return {
        "psnr": psnr(rgb, gt), "flip": flip(rgb, gt) if with_flip else None, "relmse": relmse(rgb, gt),
        "fail_fraction": float(np.mean(fail)), "fail_fraction_inner": float(np.mean(fail[~border])) if (~border).any() else None,
        "psnr_off_edges": masked_psnr(rgb, gt, ~edges), "psnr_inner": masked_psnr(rgb, gt, inner),
        "edge_error_share": float(se[edges].sum() / tot) if tot > 0 else 0.0,
        "border_error_share": float(se[border & ~edges].sum() / tot) if tot > 0 else 0.0,
        "edge_fraction": float(edges.mean()),
    }
