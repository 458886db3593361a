"""Products of many rows with a small matrix or vector (points (N, 3) @ (3, k)), with numpy's BLAS held
to one thread while they run.

Why: numpy's BLAS (OpenBLAS) splits a product of tens of thousands of rows over its threads, and its
worker threads then busy-wait for more work for a long while after it; on a machine of few cores that
takes a core from XLA and Mitsuba for the rest of the frame. One thread computes such a product quickly
(faster than numpy's einsum or an explicit sum over the three columns), and holding the thread count is
cheap (threadpoolctl). The result equals the plain ``a @ b``: every output row is computed by the same
kernel, whatever the thread count.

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

    return ThreadpoolController()  # looks up the loaded BLAS libraries, once


def one_blas_thread():
    """Context manager: numpy's BLAS on one thread inside, as before outside."""
    return _controller().limit(limits=1, user_api="blas")


def matmul(a, b) -> np.ndarray:
    """``a @ b`` of numpy arrays with the BLAS on one thread (rows (N, k) by (k,) or (k, m), small k)."""
    with one_blas_thread():
        return np.asarray(a) @ np.asarray(b)
