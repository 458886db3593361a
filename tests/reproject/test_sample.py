"""Lookups: bilinear / nearest at continuous screen positions against the scalar numpy reference."""
import jax
import numpy as np
import jax.numpy as jnp

from reproject import sample
from reproject.sample import pixel_centers

bilinear = jax.jit(sample.bilinear)
nearest = jax.jit(sample.nearest)
inside_screen = jax.jit(sample.inside_screen, static_argnums=(1, 2))
from tests.reproject.test_numpy_reference import bilinear_ref, nearest_ref


def test_pixel_centers_convention():
    p = np.asarray(pixel_centers(3, 4))
    assert p.shape == (3, 4, 2)
    assert tuple(p[0, 0]) == (0.5, 0.5)
    assert tuple(p[2, 1]) == (1.5, 2.5)  # (x, y) = (j + 0.5, i + 0.5)


def test_bilinear_matches_reference_and_is_exact_at_centres():
    rng = np.random.default_rng(0)
    buf = rng.random((5, 7, 3)).astype(np.float32)
    pos = np.concatenate([rng.uniform(-3, 10, (40, 2)), np.asarray(pixel_centers(5, 7)).reshape(-1, 2)]).astype(np.float32)
    got = np.asarray(bilinear(jnp.asarray(buf), jnp.asarray(pos)))
    ref = np.array([bilinear_ref(buf, x, y) for x, y in pos])
    np.testing.assert_allclose(got, ref, atol=1e-6)
    centres = got[40:].reshape(5, 7, 3)
    assert np.array_equal(centres, buf)  # exactly the texels, not just close


def test_nearest_matches_reference_and_handles_inf():
    rng = np.random.default_rng(1)
    z = rng.random((4, 6)).astype(np.float32)
    z[1, 2] = np.inf
    pos = rng.uniform(-2, 8, (50, 2)).astype(np.float32)
    got = np.asarray(nearest(jnp.asarray(z), jnp.asarray(pos)))
    ref = np.array([nearest_ref(z, x, y) for x, y in pos])
    assert np.array_equal(got, ref)
    assert float(nearest(jnp.asarray(z), jnp.asarray([2.5, 1.5]))) == np.inf


def test_lookups_finite_for_huge_and_infinite_positions():
    buf = jnp.ones((3, 5, 2))
    pos = jnp.asarray([[1e30, -1e30], [np.inf, -np.inf], [-3e38, 3e38], [0.0, 0.0]], jnp.float32)
    for fn in (bilinear, nearest):
        out = np.asarray(fn(buf, pos))
        assert np.all(out == 1.0)


def test_one_by_one_and_inside_flag():
    buf = jnp.full((1, 1, 3), 0.25)
    pos = jnp.asarray([[0.5, 0.5], [7.0, -2.0]], jnp.float32)
    assert np.all(np.asarray(bilinear(buf, pos)) == 0.25)
    assert np.all(np.asarray(nearest(buf, pos)) == 0.25)
    ins = np.asarray(inside_screen(jnp.asarray([[0.0, 0.0], [4.99, 2.99], [5.0, 1.0], [-0.01, 1.0], [1.0, 3.0]]), 3, 5))
    assert ins.tolist() == [True, True, False, False, False]
