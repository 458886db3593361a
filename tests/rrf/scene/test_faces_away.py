"""Pixels seen from below a one-sided BSDF's shading hemisphere (``gbuffer.faces_away``): Mitsuba
renders them black (its BSDFs' cos_theta_i <= 0 test), so the renderer shades them black and the
training data leave them out. The scene (tests/data/scenes/smooth_normals.xml) has a PLY wedge whose
smoothed vertex normals lean away from the camera near its top edge, and the same mesh under a
twosided BSDF, whose back-facing pixels Mitsuba lights (not masked)."""
from __future__ import annotations

import numpy as np
import pytest

from rrf.scene.camera import make_camera
from rrf.scene.gbuffer import faces_away, trace_gbuffer
from rrf.scene.load import load_scene
from rrf.scene.reference import trace_paths

BOXES = dict(light_box=[[-0.5, 1.5, 0.5], [0.5, 2.5, 1.5]], camera_box=[[-2, 1, 2.5], [2, 1.6, 3.5]],
             target_box=[[-0.5, 0, -0.5], [0.5, 0.5, 0.5]])


@pytest.fixture(scope="module")
def wedges(mi, data_dir):
    sc = load_scene("xml", str(data_dir / "scenes" / "smooth_normals.xml"), **BOXES)
    cam = make_camera((0.0, 1.35, 4.4), (0.0, 0.3, 0.0), (0, 1, 0), 40, 48, 48)
    sc.set_light(np.array([0.0, 2.0, 1.0]))
    tv = trace_gbuffer(sc, cam)
    return sc, cam, tv


def test_masked_pixels_are_exactly_those_mitsuba_renders_black(wedges):
    sc, cam, tv = wedges
    g = tv.gbuffer
    away = faces_away(sc, g)
    cos = (g.normal * g.view).sum(-1)
    one, two = sc.object_index("wedge"), sc.object_index("wedge-2s")
    assert not sc.one_sided[two] and sc.one_sided[one]
    assert (away == (g.object_id == one) & (cos <= 0)).all()
    assert away.sum() >= 20  # the scene has them (the test can fail)
    back_2s = (g.object_id == two) & (cos <= 0)
    assert back_2s.sum() >= 20 and not away[back_2s].any()
    hit = g.hit.reshape(-1)
    full = np.zeros((hit.size, 3))
    full[hit] = trace_paths(sc, tv.origins[hit], tv.dirs[hit], 16, 0, -1)
    full = full.reshape(*g.shape, 3)
    assert full[away].max() == 0.0  # Mitsuba: black, whatever the samples
    assert (full[back_2s].max(-1) > 0).all()  # a back side is lit


def test_renderer_shades_them_black_and_only_them(wedges):
    """Full frame and subset render: indirect 0 at the masked pixels, the model's prediction
    elsewhere (a random model, nonzero at the hit pixels)."""
    from rrf.realtime.renderer import render_frame
    from tests.rrf.model.test_ensemble import _random_model

    sc, cam, tv = wedges
    away = faces_away(sc, tv.gbuffer)
    model = _random_model()
    fr = render_frame(sc, model, cam, [sc.light_position], blend=0.0)
    assert (fr.indirect[away] == 0).all() and (fr.direct[away] == 0).all()
    others = fr.gbuffer.hit & ~away
    assert (np.abs(fr.indirect[others]).max(-1) > 0).mean() > 0.99
    pix = np.flatnonzero((away | others).reshape(-1))
    sub = render_frame(sc, model, cam, [sc.light_position], pixels=pix, blend=0.0)
    np.testing.assert_array_equal(sub.indirect[away], 0.0)
    np.testing.assert_allclose(sub.indirect[others], fr.indirect[others], rtol=1e-5, atol=1e-6)


def test_training_views_leave_them_out(wedges):
    from rrf.scene.training_data import View, shaded_pixels, view_samples, view_target

    sc, cam, tv = wedges
    away = faces_away(sc, tv.gbuffer).reshape(-1)
    keep = shaded_pixels(sc, tv.gbuffer)
    np.testing.assert_array_equal(keep, tv.gbuffer.hit.reshape(-1) & ~away)
    view = View(light=np.array([0.0, 2.0, 1.0]), camera=cam, light_index=0, camera_index=0)
    s = view_samples(sc, view, spp=2, seed=0)
    np.testing.assert_array_equal(s["pixel"], np.flatnonzero(keep))
    _, px = view_target(sc, view, spp=2, seed=1)
    np.testing.assert_array_equal(px, s["pixel"])  # the second estimate pairs with the samples
