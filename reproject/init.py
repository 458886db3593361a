"""Seeds (initial source positions q_0) of the fixed-point search, (x, y) screen pixels.

p is the B-frame pixel centre at t + alpha.
- plain:  q_0 = p.
- dual:   forward  q_0 = p + alpha * V^b_{t+1}[p].xy,   backward  q_0 = p + (1 - alpha) * V^f_t[p].xy
          (the other direction's flow at p approximates where the point came from / goes to).
- latest: forward  q_0 = p - (alpha / alpha') d'^f,     backward  q_0 = p - ((1 - alpha) / (1 - alpha')) d'^b,
          with d' = p - q'_m the converged displacement of the previous B-frame at alpha'.
          Without a previous B-frame pass d' = 0 (the seed is then p, a duplicate of plain).
"""
from __future__ import annotations

import jax.numpy as jnp

from .sample import bilinear


def plain_seed(p: jnp.ndarray) -> jnp.ndarray:
    return p


def dual_seed(p: jnp.ndarray, other_flow: jnp.ndarray, s) -> jnp.ndarray:
    """p + s * other_flow[p].xy; s = alpha for the forward search (other = V^b_{t+1}), 1 - alpha backward (other = V^f_t)."""
    return p + s * bilinear(other_flow[..., :2], p)


def latest_seed(p: jnp.ndarray, prev_disp: jnp.ndarray, scale) -> jnp.ndarray:
    """p - scale * d', scale = alpha / alpha' forward, (1 - alpha) / (1 - alpha') backward."""
    return p - scale * prev_disp


def build_seeds(p, other_flow, s, prev_disp, scale, plain: bool, dual: bool, latest: bool) -> jnp.ndarray:
    """Stack the enabled seeds into (S, H, W, 2), in the order plain, dual, latest (ties go to the first)."""
    seeds = []
    if plain:
        seeds.append(plain_seed(p))
    if dual:
        seeds.append(dual_seed(p, other_flow, s))
    if latest:
        seeds.append(latest_seed(p, prev_disp, scale))
    return jnp.stack(seeds, axis=0)
