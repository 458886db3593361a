"""Cameras (rrf.scene.camera) against Mitsuba's own perspective sensor, and view depth analytically."""
from __future__ import annotations

import numpy as np
import pytest

from rrf.scene.camera import make_camera, mitsuba_sensor_dict, pixel_centres, primary_rays, project, screen_directions

# Non-square films, tilted and non-orthogonal up vectors, up not along y.
CAMERAS = [
    dict(origin=(0.0, 0.0, 3.9), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=39.3077, width=24, height=20),
    dict(origin=(0.7, -0.3, 2.5), target=(-0.2, 0.1, 0.0), up=(0.3, 1.0, 0.2), fov=55.0, width=31, height=17),
    dict(origin=(-1.5, 1.0, 1.0), target=(0.3, -0.2, -0.4), up=(0.1, 0.2, 1.0), fov=25.0, width=16, height=40),
]


def _forward(cam) -> np.ndarray:
    f = np.asarray(cam.target, np.float64) - np.asarray(cam.origin, np.float64)
    return f / np.linalg.norm(f)


def _sensor(mi, cam):
    return mi.load_dict(mitsuba_sensor_dict(cam))


def _points_in_front(cam, n, rng) -> np.ndarray:
    """Random points in a cone around the forward axis (some outside the frustum), depth 0.3..6."""
    f = _forward(cam)
    e1 = np.cross(f, [0.37, 0.71, 0.6])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(f, e1)
    depth = rng.uniform(0.3, 6.0, n)
    a, b = rng.uniform(-0.6, 0.6, (2, n))
    return np.asarray(cam.origin) + depth[:, None] * (f + a[:, None] * e1 + b[:, None] * e2)


@pytest.mark.parametrize("k", range(len(CAMERAS)))
def test_project_matches_mitsuba_sample_direction(mi, k):
    import drjit as dr

    cam = make_camera(**CAMERAS[k])
    rng = np.random.default_rng(k)
    pts = _points_in_front(cam, 400, rng)
    it = dr.zeros(mi.Interaction3f, len(pts))
    it.p = mi.Point3f(*pts.T.astype(np.float32))
    ds, weight = _sensor(mi, cam).sample_direction(it, mi.Point2f(0.5, 0.5), True)
    uv = np.array(ds.uv, np.float64).reshape(2, -1).T  # Mitsuba: (2, N), film pixels
    inside = np.array(weight, np.float64).reshape(3, -1).T.max(1) > 0
    assert inside.sum() > 100 and (~inside).sum() > 10  # both cases exercised
    # Mitsuba's distance and direction give the view depth independently: dist * cos(angle to forward).
    to_cam = np.array(ds.d, np.float64).reshape(3, -1).T  # from the point toward the sensor
    mi_depth = np.array(ds.dist, np.float64).ravel() * (-(to_cam @ _forward(cam)))
    for xp_name in ("np", "jnp"):
        if xp_name == "np":
            proj = np.asarray(project(cam, pts, np))
        else:
            import jax.numpy as jnp

            proj = np.asarray(project(cam, jnp.asarray(pts, jnp.float32)), np.float64)
        err = np.abs(proj[inside, :2] - uv[inside]).max()
        assert err < 1e-3, f"{xp_name}: screen position differs from Mitsuba by {err} px"
        np.testing.assert_allclose(proj[inside, 2], mi_depth[inside], rtol=2e-5, atol=1e-5)
        # depth is also the plain dot product with the forward axis
        np.testing.assert_allclose(proj[:, 2], (pts - cam.origin) @ _forward(cam), rtol=2e-5, atol=1e-5)


def test_points_behind_camera_have_nonpositive_depth(tiny_camera):
    cam = tiny_camera()
    f = _forward(cam)
    behind = np.asarray(cam.origin) - np.outer([1.0, 5.0], f) + [[0.1, 0.2, 0.0], [0.0, 0.0, 0.0]]
    assert (np.asarray(project(cam, behind, np))[:, 2] <= 0).all()


@pytest.mark.parametrize("k", range(len(CAMERAS)))
def test_primary_rays_match_mitsuba_sample_ray(mi, k):
    cam = make_camera(**CAMERAS[k])
    W, H = cam.width, cam.height
    ii, jj = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
    film = np.stack([(jj.ravel() + 0.5) / W, (ii.ravel() + 0.5) / H])  # row-major pixel centres
    ray, _ = _sensor(mi, cam).sample_ray(0.0, 0.5, mi.Point2f(*film.astype(np.float32)), mi.Point2f(0.5, 0.5))
    mi_d = np.array(ray.d, np.float64).reshape(3, -1).T
    mi_o = np.array(ray.o, np.float64).reshape(3, -1).T  # on the near plane, along the same ray
    o, d = primary_rays(cam)
    assert o.shape == d.shape == (H * W, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    assert np.abs(d - mi_d).max() < 1e-5
    np.testing.assert_allclose(o, np.broadcast_to(cam.origin, o.shape))
    assert np.abs(np.cross(mi_o - o, d)).max() < 1e-5
    # Arbitrary (non-centre) screen positions too.
    rng = np.random.default_rng(10 + k)
    xy = rng.uniform(0, 1, (200, 2)) * [W, H]
    ray, _ = _sensor(mi, cam).sample_ray(0.0, 0.5, mi.Point2f(*(xy / [W, H]).T.astype(np.float32)), mi.Point2f(0.5, 0.5))
    assert np.abs(screen_directions(cam, xy) - np.array(ray.d).reshape(3, -1).T).max() < 1e-5


def test_pixel_centres_convention():
    c = pixel_centres(3, 2)
    assert c.shape == (2, 3, 2)
    np.testing.assert_array_equal(c[1, 2], [2.5, 1.5])  # row 1, column 2 -> (x, y) = (j + .5, i + .5)
    assert not c.flags.writeable and pixel_centres(3, 2) is c  # one shared array per size: callers cannot edit it


def test_screen_directions_equal_the_broadcast_formula_bit_for_bit():
    """The per-component evaluation gives what the plain (..., 3) broadcast expression gives, exactly."""
    from rrf.scene.camera import basis, tan_half_fov

    rng = np.random.default_rng(3)
    for k in range(6):
        o = rng.uniform(-2, 2, 3)
        cam = make_camera(o, o + rng.normal(size=3), (0.0, 1.0, 0.0), float(rng.uniform(10, 120)),
                          int(rng.integers(1, 70)), int(rng.integers(1, 70)))
        xy = np.concatenate([pixel_centres(cam.width, cam.height).reshape(-1, 2),
                             rng.uniform(-5, 80, (300, 2))])
        r, u, f = basis(cam)
        tx, ty = tan_half_fov(cam)
        sx = (2.0 * xy[:, 0] / cam.width - 1.0) * tx
        sy = (1.0 - 2.0 * xy[:, 1] / cam.height) * ty
        d = sx[:, None] * r + sy[:, None] * u + f
        np.testing.assert_array_equal(screen_directions(cam, xy), d / np.linalg.norm(d, axis=-1, keepdims=True))


def test_view_depth_is_along_forward_axis_not_the_ray(scenes, tiny_camera):
    """Camera looking down -z at the Cornell back wall (plane z = -1) from z = 3: depth 4 everywhere."""
    from rrf.scene.gbuffer import render_gbuffer

    sc = scenes("cornell_box")
    cam = tiny_camera(origin=(0.0, 0.6, 3.0), target=(0.0, 0.6, -1.0), fov=12.0)
    g, _ = render_gbuffer(sc, cam, with_direct=False)
    assert (g.object_id == sc.object_index("back")).all()
    np.testing.assert_allclose(g.position[..., 2], -1.0, atol=1e-5)
    np.testing.assert_allclose(g.depth, 4.0, rtol=1e-6)
    t = np.linalg.norm(g.position - np.asarray(cam.origin, np.float32), axis=-1)
    assert t.max() - t.min() > 0.01  # the ray distance varies across the image
    np.testing.assert_allclose(t, 4.0 / (-g.ray_dir[..., 2]), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(project(cam, g.position.astype(np.float64), np))[..., 2], 4.0, rtol=1e-5)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(origin=(0, 0, 1), target=(0, 0, 1)), "target equals its origin"),
        (dict(origin=(0, 0, 1), target=(0, 0, 0), up=(0, 0, 1)), "parallel"),
        (dict(origin=(0, 0, 1), target=(0, 0, 0), fov=180.0), "fov"),
        (dict(origin=(0, 0, 1), target=(0, 0, 0), width=0), "size"),
        (dict(origin=(0, np.nan, 1), target=(0, 0, 0)), "finite"),
    ],
)
def test_make_camera_rejects_degenerate_input(kwargs, words):
    with pytest.raises(ValueError, match=words):
        make_camera(**kwargs)
