"""A frame against its reference: relMSE, PSNR and FLIP of the whole frame and of each channel group.

Groups (docs/design.md, frame file): ``full`` = R, G, B (the whole frame, always compared);
``direct`` = direct.R/G/B and ``indirect`` = indirect.R/G/B, compared where both frames hold them.
The metrics are ``frames.metrics``' (the benchmarks' numbers): relMSE on linear radiance, PSNR in dB on
clamped sRGB (identical images give ``frames.metrics.psnr``'s cap, 100 dB), mean HDR-FLIP. FLIP is
``None`` where the reference's group is black (HDR-FLIP is undefined there).
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from frames.exr import DIRECT, INDIRECT, RGB, stack
from frames.metrics import flip, psnr, relmse

#: Channel group -> its channels, in the order they are compared and printed.
GROUPS = {"full": RGB, "direct": DIRECT, "indirect": INDIRECT}


class CompareError(ValueError):
    """Two frames cannot be compared; the message is one line and names the frame at fault."""


def _group_present(channels: Mapping[str, np.ndarray], name: str, group: str) -> bool:
    """Whether ``channels`` hold every channel of ``group``; some but not all is an error."""
    have = [c in channels for c in GROUPS[group]]
    if any(have) and not all(have):
        missing = [c for c, h in zip(GROUPS[group], have) if not h]
        raise CompareError(f"{name}: channel group {group!r} is incomplete: missing {', '.join(missing)}")
    return all(have)


def group_pairs(a: Mapping[str, np.ndarray], ref: Mapping[str, np.ndarray], a_name: str = "A",
                ref_name: str = "REF") -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(frame, reference) radiance (H, W, 3) of every group both channel dicts hold, ``full`` first.

    Raises CompareError for: a group in one frame only (naming the frame that lacks it), ``full``
    missing, different frame sizes, a NaN or infinity in a compared channel."""
    pairs = {}
    for group in GROUPS:
        in_a, in_ref = _group_present(a, a_name, group), _group_present(ref, ref_name, group)
        if in_a != in_ref:
            lacking, holding = (a_name, ref_name) if in_ref else (ref_name, a_name)
            raise CompareError(f"channel group {group!r} ({', '.join(GROUPS[group])}) is in {holding} "
                               f"but missing from {lacking}")
        if group == "full" and not in_a:
            raise CompareError(f"{a_name} and {ref_name} have no R, G, B channels to compare")
        if in_a:
            pairs[group] = (stack(a, GROUPS[group]), stack(ref, GROUPS[group]))
    (x, r) = pairs["full"]
    if x.shape != r.shape:
        raise CompareError(f"frame sizes differ: {a_name} is {x.shape[1]}x{x.shape[0]}, "
                           f"{ref_name} is {r.shape[1]}x{r.shape[0]} (WxH)")
    for group, (x, r) in pairs.items():
        for name, img in ((a_name, x), (ref_name, r)):
            if not np.isfinite(img).all():
                raise CompareError(f"{name}: channel group {group!r} holds NaN or infinite values")
    return pairs


def metrics_of(x: np.ndarray, ref: np.ndarray) -> dict:
    """relMSE, PSNR (dB) and FLIP (None for a black reference) of one (H, W, 3) pair."""
    try:
        flip_err = flip(x, ref)
    except ValueError:
        flip_err = None
    return {"relmse": relmse(x, ref), "psnr": psnr(x, ref), "flip": flip_err}


def compare_frames(a: Mapping[str, np.ndarray], ref: Mapping[str, np.ndarray], a_name: str = "A",
                   ref_name: str = "REF") -> dict:
    """The comparison record: ``width``, ``height``, ``groups`` = {group: {relmse, psnr, flip}} for the
    groups both frames hold, and ``absent``, the groups neither holds."""
    pairs = group_pairs(a, ref, a_name, ref_name)
    h, w = pairs["full"][0].shape[:2]
    return {"width": int(w), "height": int(h),
            "groups": {g: metrics_of(x, r) for g, (x, r) in pairs.items()},
            "absent": [g for g in GROUPS if g not in pairs]}


def format_table(record: dict) -> str:
    """The record's numbers as a small text table, one line per group."""
    lines = [f"{'group':<10}{'relMSE':>12}{'PSNR dB':>10}{'FLIP':>10}"]
    for group, m in record["groups"].items():
        fl = "-" if m["flip"] is None else f"{m['flip']:.4f}"
        lines.append(f"{group:<10}{m['relmse']:>12.4e}{m['psnr']:>10.2f}{fl:>10}")
    if any(m["flip"] is None for m in record["groups"].values()):
        lines.append("FLIP -: the reference's group is black (HDR-FLIP undefined)")
    if record["absent"]:
        lines.append(f"not in either frame: {', '.join(record['absent'])}")
    return "\n".join(lines)
