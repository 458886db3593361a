"""Stream compaction on the device with static shapes, for XLA's CPU backend (used by the reprojection
kernel's extra-seed pass and the leaf-blending weights). It sits in this bottom layer because
``reproject`` and ``rrf.model`` both need it.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp


def compaction(mask, size: int):
    """(slot, order) of a boolean ``mask`` (N,): ``slot`` (N,) int32 each true element's place in the
    compacted list (the inclusive count of true elements up to it, minus 1; meaningless where false);
    ``order`` (size,) int32 the indices of the true elements in ascending order, then N (unused; true
    elements beyond ``size`` are dropped).

    The count is an associative scan (log-depth passes of fused adds, cheaper than XLA's CPU cumsum)
    and the order a scatter (cheaper than ``jnp.nonzero`` there); both exact on int32."""
    n = mask.shape[0]
    slot = jax.lax.associative_scan(jnp.add, mask.astype(jnp.int32)) - 1
    order = jnp.full(size, n, jnp.int32).at[jnp.where(mask, slot, size)].set(jnp.arange(n, dtype=jnp.int32), mode="drop")
    return slot, order
