"""Fixed-point search: fori_loop JAX version against the per-pixel Python-loop numpy reference; seeds."""
import jax
import numpy as np
import jax.numpy as jnp

from reproject import init as rinit
from reproject import search as rsearch
from reproject.sample import pixel_centers
from reproject.search import search_frame, search_frames

# Jitted wrappers: op-by-op dispatch would compile every primitive separately (slow on 2 cores).
fixed_point_search = jax.jit(rsearch.fixed_point_search, static_argnums=(4,))
search = jax.jit(rsearch.search, static_argnums=(4,))
best_of_seeds = jax.jit(rsearch.best_of_seeds)
search_eps = jax.jit(rsearch.search, static_argnums=(4,))
build_seeds = jax.jit(rinit.build_seeds, static_argnums=(5, 6, 7))
from tests.reproject.test_numpy_reference import bilinear_ref, search_ref


def _smooth_flow(h, w, seed=0, amp=2.0):
    rng = np.random.default_rng(seed)
    y, x = np.meshgrid(np.arange(h) + 0.5, np.arange(w) + 0.5, indexing="ij")
    c = rng.uniform(-1, 1, 6)
    fx = amp * (c[0] + 0.1 * c[1] * x + 0.1 * c[2] * np.sin(y))
    fy = amp * (c[3] + 0.1 * c[4] * y + 0.1 * c[5] * np.cos(x))
    fz = rng.uniform(-0.3, 0.3, (h, w))
    return np.stack([fx, fy, fz], -1).astype(np.float32)


def test_fori_search_equals_python_loop_reference():
    h, w = 6, 7
    flow = _smooth_flow(h, w)
    depth = np.random.default_rng(2).uniform(1, 3, (h, w)).astype(np.float32)
    depth[0, 0] = np.inf
    seed = np.asarray(pixel_centers(h, w)) + np.random.default_rng(3).uniform(-1, 1, (h, w, 2)).astype(np.float32)
    for s, m in ((0.3, 3), (0.9, 5), (0.0, 2), (1.0, 0)):
        got = fixed_point_search(jnp.asarray(flow), jnp.asarray(depth), s, jnp.asarray(seed), m)
        pos, res, z = search_ref(flow, depth, s, seed, m)
        np.testing.assert_allclose(np.asarray(got.pos), pos, atol=2e-5)
        fin = np.isfinite(res)
        assert np.array_equal(np.isfinite(np.asarray(got.residual)), fin)
        np.testing.assert_allclose(np.asarray(got.residual)[fin], res[fin], atol=2e-5)
        np.testing.assert_allclose(np.asarray(got.depth), z, rtol=1e-6)


def test_search_converges_on_constant_flow():
    h, w = 8, 9
    flow = np.zeros((h, w, 3), np.float32)
    flow[..., 0], flow[..., 1], flow[..., 2] = 2.0, -1.0, 0.5
    r = search_frame(jnp.asarray(flow), jnp.ones((h, w)), 0.5, iterations=1)
    p = np.asarray(pixel_centers(h, w))
    np.testing.assert_allclose(np.asarray(r.pos), p - [1.0, -0.5], atol=1e-6)
    interior = np.asarray(r.inside)
    assert np.all(np.asarray(r.residual)[interior] < 1e-5)
    np.testing.assert_allclose(np.asarray(r.depth), 1.25)


def test_vmap_over_alphas_equals_single_calls():
    h, w = 6, 7
    flow = jnp.asarray(_smooth_flow(h, w, 4))
    depth = jnp.ones((h, w))
    ss = jnp.asarray([0.25, 0.5, 0.75])
    many = search_frames(flow, depth, ss, iterations=3)
    for k in range(3):
        one = search_frame(flow, depth, ss[k], iterations=3)
        np.testing.assert_allclose(np.asarray(many.pos[k]), np.asarray(one.pos), atol=1e-6)


def test_seeds_match_slide_formulas():
    h, w = 4, 5
    p = pixel_centers(h, w)
    other = _smooth_flow(h, w, 5)
    disp = np.random.default_rng(6).uniform(-2, 2, (h, w, 2)).astype(np.float32)
    seeds = np.asarray(build_seeds(p, jnp.asarray(other), 0.4, jnp.asarray(disp), 0.5, True, True, True))
    pn = np.asarray(p)
    assert seeds.shape == (3, h, w, 2)
    np.testing.assert_allclose(seeds[0], pn)
    dual = np.array([[pn[i, j] + 0.4 * bilinear_ref(other[..., :2], *pn[i, j]) for j in range(w)] for i in range(h)])
    np.testing.assert_allclose(seeds[1], dual, atol=1e-6)
    np.testing.assert_allclose(seeds[2], pn - 0.5 * disp, atol=1e-6)
    only = np.asarray(build_seeds(p, jnp.asarray(other), 0.4, jnp.asarray(disp), 0.5, False, True, False))
    assert only.shape == (1, h, w, 2)


def test_lowest_residual_seed_wins():
    h, w = 5, 6
    flow = np.zeros((h, w, 3), np.float32)
    flow[..., 0] = 3.0
    p = np.asarray(pixel_centers(h, w))
    good = p - [1.5, 0.0]  # the exact answer for s = 0.5 with 0 iterations
    bad = p + [2.0, 2.0]
    res = search(jnp.asarray(flow), jnp.ones((h, w)), 0.5, jnp.asarray(np.stack([bad, good])), 0)
    ok = good[..., 0] >= 0
    np.testing.assert_allclose(np.asarray(res.pos)[ok], good[ok])
    both = fixed_point_search(jnp.asarray(flow), jnp.ones((h, w)), 0.5, jnp.asarray(np.stack([bad, good])), 0)
    picked = best_of_seeds(both)
    assert np.all(np.asarray(picked.residual) == np.min(np.asarray(both.residual), axis=0))


def test_nearest_converged_seed_wins_over_lower_residual():
    # Two seeds converge (e < eps1) on different surfaces: the nearer wins even with a larger residual;
    # a non-converged seed never beats a converged one; with none converged, the lowest residual wins.
    h, w = 1, 3
    res = rsearch.SearchResult(
        pos=jnp.asarray(np.stack([np.full((h, w, 2), 1.0), np.full((h, w, 2), 2.0)])),
        residual=jnp.asarray([[[0.0, 0.0, 5.0]], [[0.3, 2.0, 4.0]]]),
        depth=jnp.asarray([[[10.0, 10.0, 1.0]], [[5.0, 1.0, 9.0]]]),
        inside=jnp.ones((2, h, w), bool),
    )
    picked = jax.jit(rsearch.best_of_seeds)(res, 0.5, 0.05)
    assert np.asarray(picked.depth).tolist() == [[5.0, 10.0, 9.0]]
    plain = best_of_seeds(res)
    assert np.asarray(plain.depth).tolist() == [[10.0, 10.0, 9.0]]


def test_default_eps1_separates_correct_from_wrong_matches():
    # The measurement behind eps1 = 0.5 px: on the demo scene (zoom + rotation + pan background, moving box),
    # forward searches whose true source is visible at t end with residual ~1e-4 px, while those whose
    # surface is hidden at t (disoccluded) end about alpha * (relative motion) ~ 1-5 px away. 0.5 px leaves
    # room for flow noise (``python -m reproject.evaluate``'s noisy-flow sweep).
    from reproject.params import SearchParams
    from reproject.synthetic import demo_scene

    eps1 = SearchParams().eps1
    scene = demo_scene(64, 96)
    prev, _ = scene.frames()
    h, w = prev.depth.shape
    q = np.asarray(pixel_centers(h, w), np.float64)
    _, _, fg0 = scene.render(0.0)
    pad = np.pad(fg0, 2, mode="edge")
    near_edge = np.zeros_like(fg0)
    for di in range(-2, 3):
        for dj in range(-2, 3):
            near_edge |= pad[2 + di:2 + di + h, 2 + dj:2 + dj + w] != fg0
    for alpha in (0.5, 0.75):
        e = np.asarray(search_frame(jnp.asarray(prev.fwd), jnp.asarray(prev.depth), alpha, iterations=3).residual)
        _, _, fg = scene.render(alpha)
        src = np.where(fg[..., None], q - alpha * np.asarray(scene.fg_velocity), scene.bg_source(q, alpha))
        on = (src[..., 0] >= 0) & (src[..., 0] < w) & (src[..., 1] >= 0) & (src[..., 1] < h)
        i = np.clip(src[..., 1].astype(int), 0, h - 1)
        j = np.clip(src[..., 0].astype(int), 0, w - 1)
        visible = on & (fg0[i, j] == fg)
        good = visible & ~near_edge[i, j]
        hidden = on & ~visible & ~near_edge[i, j]
        assert good.sum() > 0.8 * h * w and hidden.sum() > 10
        assert np.percentile(e[good], 99) < 0.01 * eps1
        assert np.percentile(e[hidden], 5) > 2 * eps1
