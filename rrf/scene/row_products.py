"""Products of many rows with a small matrix or vector (points (N, 3) @ (3, k)), with numpy's BLAS held
to one thread while they run.

Why: numpy's BLAS (OpenBLAS) splits a product of ~65k rows or more over its threads, and its worker
threads then busy-wait for more work for ~120 ms. Measured on this 2-core machine: process CPU of
120 ms during a 250 ms sleep after one (262144, 3) @ (3, 3) product, 0 ms after the same product on one
thread. In a frame that steals one of the two cores from XLA and Mitsuba for the rest of the frame:
a 512x512 renderer frame in motion took 150.6 ms with the threaded products and 117.9 ms without
(same process, frames alternated; README, "A BLAS thread that took a core"). One thread computes such a
product in ~1.8 ms (262144 rows), several times faster than numpy's einsum or an explicit sum over
the three columns; holding the thread count costs ~25 us per call (threadpoolctl). The result equals
the plain ``a @ b``: every output row is computed by the same kernel, whatever the thread count.

Every (N, 3)-by-small product on a frame's pixels or a mesh's vertices in the scene layer goes through
:func:`matmul` (or runs inside :func:`one_blas_thread`). Outside these calls numpy's BLAS keeps the
threads it was given; the limit is process-wide while it holds, so a product another thread of the
process runs at that moment runs on one thread too.
"""
from __future__ import annotations

import functools

import numpy as np


@functools.lru_cache(maxsize=1)
def _controller():
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()  # ~2 ms: it looks up the loaded BLAS libraries once


def one_blas_thread():
    """Context manager: numpy's BLAS on one thread inside, as before outside."""
    return _controller().limit(limits=1, user_api="blas")


def matmul(a, b) -> np.ndarray:
    """``a @ b`` of numpy arrays with the BLAS on one thread (rows (N, k) by (k,) or (k, m), small k)."""
    with one_blas_thread():
        return np.asarray(a) @ np.asarray(b)
