"""A real fusion boundary for XLA's CPU backend (used by the reprojection kernel and the leaf-blending grouping).

XLA fuses an expensive producer (a gather, a reduction over a small window) into every consumer of
its result and runs it again in each, or into one loop fusion where it no longer vectorises;
``lax.optimization_barrier`` does not stop that (it is expanded before fusion). A loop boundary is a
real one. It sits in this bottom layer because ``reproject`` and ``rrf.model`` both need it.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp


def materialize(tree, token):
    """``tree`` computed once, into buffers: the body of a one-trip ``fori_loop`` whose trip count
    depends on the traced scalar ``token`` (so XLA cannot unroll it away). Measured: a gather of
    packed rows with several consumers costs 2-3x a single fused one; the counting sort's in-block
    ranks cost ~2x when fused into their consumer."""
    n = jnp.maximum(jnp.int32(1), (jnp.asarray(token) > 0).astype(jnp.int32))  # always 1
    return jax.lax.fori_loop(0, n, lambda _, c: tree, jax.tree.map(jnp.zeros_like, tree))
