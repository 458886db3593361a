"""frames.compaction against a plain numpy reference (np.flatnonzero, np.cumsum)."""
from __future__ import annotations

import jax
import numpy as np
import pytest

from frames.compaction import compaction


@pytest.mark.parametrize("n, p, size", [(1, 1.0, 1), (37, 0.0, 40), (1000, 0.03, 1024), (4096, 0.5, 4096),
                                        (5000, 0.9, 1024)])
def test_compaction_equals_flatnonzero(n, p, size):
    mask = np.random.default_rng(n).random(n) < p
    slot, order = jax.jit(compaction, static_argnums=1)(mask, size)
    slot, order = np.asarray(slot), np.asarray(order)
    want = np.flatnonzero(mask)[:size]  # beyond ``size`` the true elements are dropped
    assert order.dtype == np.int32 and order.shape == (size,)
    np.testing.assert_array_equal(order[:want.size], want)
    np.testing.assert_array_equal(order[want.size:], n)  # unused slots hold N
    np.testing.assert_array_equal(slot[mask], np.cumsum(mask)[mask] - 1)
