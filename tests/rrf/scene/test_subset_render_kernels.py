"""Issue 12 on the Mitsuba side: a B-frame's re-render traces a pixel subset whose size changes from
frame to frame, and a new ray count must not compile new Dr.Jit kernels (measured before the fix:
two kernels per new size, ~55 ms per re-render on a cold kernel cache; the path tracer ~280 ms per
new size). Dr.Jit's kernel history says whether each launched kernel was already in its in-memory
cache (``cache_hit``)."""
import drjit as dr
import numpy as np
import pytest

from rrf.scene import gbuffer as gb
from rrf.scene.backend import is_vectorized
from rrf.scene.camera import primary_rays
from rrf.scene.load import load_scene
from rrf.scene.motion import apply_state, default_motion, object_pivot, state_at
from rrf.scene.reference import trace_paths

pytestmark = pytest.mark.skipif(not is_vectorized(), reason="Dr.Jit kernels exist in vectorised variants only")


@pytest.fixture(scope="module")
def moved():
    scene = load_scene("cornell_box")
    motion = default_motion(scene, 32, 24, 0.6, 0.4, 0.3)
    pivot = object_pivot(scene, motion.object_id)
    st = state_at(motion, 0.3, pivot)
    apply_state(scene, st)
    yield scene, st
    apply_state(scene, state_at(motion, 0.0, pivot))


def _launched(fn):
    """Compiled kernels ``fn`` launched (not copies or reductions): [(hash, cache_hit)]."""
    dr.kernel_history()  # clears the history
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        fn()
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    return [(k["hash"], bool(k["cache_hit"])) for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]


def _subset(scene, st, n, seed):
    px = np.sort(np.random.default_rng(seed).choice(st.camera.width * st.camera.height, n, replace=False))
    view = gb.trace_rows(scene, st.camera, px)
    return view, gb.direct_rows(scene, view)


def test_a_new_subset_size_reuses_the_kernels(moved):
    scene, st = moved
    first = _launched(lambda: _subset(scene, st, 50, 0))
    assert first, "no kernel launched: the test would not see a recompile"
    for n, seed in ((73, 1), (211, 2), (50, 3)):
        launched = _launched(lambda: _subset(scene, st, n, seed))
        assert launched and all(hit for _, hit in launched), f"{n} rays compiled {[h for h, hit in launched if not hit]}"
        assert {h for h, _ in launched} <= {h for h, _ in first}


def test_the_subset_rows_match_a_full_trace(moved):
    scene, st = moved
    view, direct = _subset(scene, st, 97, 4)
    full = gb.trace_gbuffer(scene, st.camera)
    np.testing.assert_array_equal(view.gbuffer.position.reshape(-1, 3), full.gbuffer.position.reshape(-1, 3)[view.pixels])
    np.testing.assert_array_equal(view.gbuffer.normal.reshape(-1, 3), full.gbuffer.normal.reshape(-1, 3)[view.pixels])
    np.testing.assert_allclose(direct, gb.direct_light(scene, full).reshape(-1, 3)[view.pixels], rtol=1e-6, atol=1e-7)


def test_a_new_ray_count_reuses_the_path_tracer(moved):
    scene, st = moved
    o, d = primary_rays(st.camera)
    first = _launched(lambda: trace_paths(scene, o[:40], d[:40], 2, 0, 3))
    again = _launched(lambda: trace_paths(scene, o[:67], d[:67], 2, 1, 3))
    assert first and again and all(hit for _, hit in again)
