"""The scene layer's row products keep numpy's BLAS on one thread, so no BLAS worker busy-waits after
them (rrf.scene.row_products): the process goes idle once a product, a projection or a frame is done.

"Idle" is measured as the process CPU time during a short sleep (every thread of the process counts).
The control case shows that the check can fail here: the same product with the BLAS's own threads
leaves a worker spinning (OpenBLAS), unless this machine's BLAS does not spin at all.
"""
import time

import numpy as np
import pytest

from rrf.scene import camera as cam_mod
from rrf.scene.row_products import matmul

ROWS = 512 * 512  # a 512x512 frame's pixels: OpenBLAS splits (N, 3) products this large over its threads
SLEEP_S = 0.3
IDLE_MS = 40.0  # a spinning worker burns ~120 ms of CPU in the first 300 ms; the kernel's tick is 10 ms


def _busy_ms_after(fn) -> float:
    fn()
    c0 = time.process_time()
    time.sleep(SLEEP_S)
    return 1e3 * (time.process_time() - c0)


def _points(n=ROWS, seed=0):
    return np.random.default_rng(seed).normal(size=(n, 3))


def test_matmul_equals_the_plain_product_and_an_independent_sum():
    a = _points(70_001)
    for b in (np.random.default_rng(1).normal(size=(3, 3)), np.array([0.3, -1.2, 0.7])):
        out = matmul(a, b)
        assert np.array_equal(out, a @ b)  # the same BLAS kernel per row, whatever the thread count
        ref = sum(a[:, k:k + 1] * b[k] for k in range(3)) if b.ndim == 2 else sum(a[:, k] * b[k] for k in range(3))
        np.testing.assert_allclose(out, ref, rtol=0, atol=1e-13)


def test_row_products_leave_the_process_idle():
    a, b = _points(), np.random.default_rng(2).normal(size=(3, 3))
    threaded = _busy_ms_after(lambda: a @ b)
    if threaded < IDLE_MS:
        pytest.skip(f"this machine's BLAS does not busy-wait after a threaded product ({threaded:.0f} ms of CPU)")
    assert _busy_ms_after(lambda: matmul(a, b)) < IDLE_MS
    assert _busy_ms_after(lambda: matmul(a, b[:, 0])) < IDLE_MS


def test_projecting_a_frame_of_points_leaves_the_process_idle(tiny_camera):
    cam = tiny_camera(width=512, height=512)
    pts = _points() + np.array([0.0, 0.0, -1.0])
    if _busy_ms_after(lambda: pts @ np.ones(3)) < IDLE_MS:
        pytest.skip("this machine's BLAS does not busy-wait after a threaded product")
    assert _busy_ms_after(lambda: cam_mod.project(cam, pts, xp=np)) < IDLE_MS
    assert _busy_ms_after(lambda: cam_mod.project_direction(cam, pts, xp=np)) < IDLE_MS
    # the same numbers as the jnp path (float64 numpy against float32 jnp: float32 tolerance)
    import jax.numpy as jnp

    got = cam_mod.project(cam, pts[:1000], xp=np)
    ref = np.asarray(cam_mod.project(cam, jnp.asarray(pts[:1000], jnp.float32), xp=jnp))
    np.testing.assert_allclose(got, ref, rtol=1e-4, atol=1e-3)


@pytest.mark.slow
def test_a_512x512_frame_in_motion_and_its_flows_leave_the_process_idle():
    """End to end: a frame with a moved object and light (G-buffer, direct light, pose localisation,
    lookup, networks), then the flows to the next frame, each followed by an idle process."""
    from rrf.realtime import renderer
    from rrf.scene.load import load_scene
    from rrf.scene.motion import apply_state, default_motion, flows_between, object_pivot, state_at
    from tests.random_models import random_rrf
    from tests.rrf.realtime.test_static_shapes import ATT

    if _busy_ms_after(lambda: _points() @ np.ones(3)) < IDLE_MS:
        pytest.skip("this machine's BLAS does not busy-wait after a threaded product")
    scene, model = load_scene("cornell_box"), random_rrf(ATT)
    motion = default_motion(scene, 512, 512, 0.35, 0.3, 0.3)
    pivot = object_pivot(scene, motion.object_id)
    frames = []
    for u in (0.0, 0.5, 1.0):  # the first render compiles; the others are timed as a sequence runs them
        st = state_at(motion, u, pivot)
        poses = apply_state(scene, st)
        frames.append((st, poses, renderer.render_frame(scene, model, st.camera, st.light[None])))
    (sa, pa, fa), (sb, pb, fb) = frames[1], frames[2]
    assert fb.gbuffer.hit.mean() > 0.5
    apply_state(scene, sb)
    assert _busy_ms_after(lambda: renderer.render_frame(scene, model, sb.camera, sb.light[None])) < IDLE_MS
    assert _busy_ms_after(lambda: flows_between(fa.gbuffer, sa, pa, fb.gbuffer, sb, pb)) < IDLE_MS
