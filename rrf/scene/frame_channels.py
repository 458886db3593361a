"""Frame-file channel dictionaries for the renders of rrf (contract: frames/exr.py, docs/design.md)."""
from __future__ import annotations

import numpy as np

from frames.exr import BWD, DIRECT, FWD, INDIRECT, RGB, unstack


def reference_channels(ref, depth: np.ndarray) -> dict:
    """R,G,B, direct.*, indirect.*, Z of a path-traced Reference."""
    ch = unstack(RGB, ref.full)
    ch.update(unstack(DIRECT, ref.direct))
    ch.update(unstack(INDIRECT, ref.indirect))
    ch["Z"] = np.asarray(depth, np.float32)
    return ch


def split_channels(direct: np.ndarray, indirect: np.ndarray, depth: np.ndarray, fwd=None, bwd=None) -> dict:
    """R,G,B = direct + indirect, the two parts, Z, and flows when given."""
    ch = unstack(RGB, np.asarray(direct, np.float32) + np.asarray(indirect, np.float32))
    ch.update(unstack(DIRECT, direct))
    ch.update(unstack(INDIRECT, indirect))
    ch["Z"] = np.asarray(depth, np.float32)
    if fwd is not None:
        ch.update(unstack(FWD, fwd))
    if bwd is not None:
        ch.update(unstack(BWD, bwd))
    return ch
