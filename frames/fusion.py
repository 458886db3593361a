"""A real fusion boundary for XLA's CPU backend (used by the reprojection kernel and the leaf-blending grouping).

XLA fuses an expensive producer (a gather, a reduction over a small window) into every consumer of
its result and runs it again in each, or into one loop fusion where it no longer vectorises;
``lax.optimization_barrier`` does not stop that (it is expanded before fusion). The boundary of a
conditional's branch is a real one. It sits in this bottom layer because ``reproject`` and ``rrf.model`` both need it.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp


def materialize(tree, token):
    """``tree`` computed once, into buffers: the true branch of a ``lax.cond`` whose predicate depends
    on the traced scalar ``token`` (always true, for any token, NaN included; XLA cannot fold it, so
    the branch stays a computation of its own, at the cost of one conditional per boundary)."""
    one = jnp.maximum(jnp.int32(1), (jnp.asarray(token) > 0).astype(jnp.int32))  # always 1
    return jax.lax.cond(one == 1, lambda: tree, lambda: jax.tree.map(jnp.zeros_like, tree))
