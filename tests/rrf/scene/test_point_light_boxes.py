"""Movable point lights each in a box of its own (rrf.scene.point_lights: ``scene.light_boxes``): the
training region holds every box and every fixed light, a frame's light stays in its box, one-line
refusals; every light on for Mitsuba (``lights_on``) renders what the file with the lights placed
there renders, and puts the unit carrier back."""
from __future__ import annotations

import numpy as np
import pytest

from rrf.scene.camera import make_camera
from rrf.scene.validation import SceneError
from tests.rrf.scene.point_light_scenes import BOX, copy_without_sidecar, load_points, one_line

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

COOL = [[300, 420, 280], [356, 470, 360]]  # a box of its own for light "cool" (XML position (330, 440, 320))
CAMERA = dict(camera_box=[[278, 273, -760]] * 2, target_box=[[278, 273, 280]] * 2)


def test_training_region_holds_every_box_and_fixed_light(mi, two_point, tmp_path):
    """Without a light box the model's lights are drawn over the bounding box of the movable lights'
    boxes and the fixed lights' XML positions; the light with a box is movable, confined to it."""
    sc = load_points(mi, copy_without_sidecar(tmp_path, two_point), light_boxes={"cool": COOL}, **CAMERA)
    warm = np.array([230.0, 450.0, 250.0])
    want = np.array([np.minimum(COOL[0], warm), np.maximum(COOL[1], warm)])
    np.testing.assert_array_equal(sc.light_box, want)
    assert [(s.name, s.movable) for s in sc.point_lights] == [("warm", False), ("cool", True)]
    assert sc.point_lights[1].box == tuple(map(tuple, np.asarray(COOL, float).tolist())) and sc.point_lights[0].box is None
    from rrf.scene.point_lights import frame_lights, movable_boxes

    np.testing.assert_array_equal(movable_boxes(sc)["cool"], COOL)
    L, C = frame_lights(sc, [[310, 430, 300]])
    np.testing.assert_array_equal(L, [warm, [310, 430, 300]])
    with pytest.raises(ValueError) as e:
        frame_lights(sc, [[290, 430, 300]])  # inside the training region, outside cool's own box
    assert "light 'cool' at [290.0, 430.0, 300.0] leaves its box" in one_line(e)


def test_a_box_in_the_sidecar_is_read(mi, two_point, tmp_path):
    import json

    xml = copy_without_sidecar(tmp_path, two_point)
    xml.with_suffix(".boxes.json").write_text(json.dumps(
        {"camera_box": CAMERA["camera_box"], "target_box": CAMERA["target_box"], "light_boxes": {"cool": COOL}}))
    sc = load_points(mi, xml)
    assert sc.point_lights[1].movable and np.array_equal(np.asarray(sc.point_lights[1].box), COOL)


@pytest.mark.parametrize("kw, words", [
    (dict(light_boxes={"sun": COOL}), "scene.light_boxes names ['sun'], not point emitters of the scene"),
    (dict(light_boxes={"cool": [[300, 420, 280], [320, 470, 360]]}),
     "scene.light_boxes.cool [[300.0, 420.0, 280.0], [320.0, 470.0, 360.0]] does not hold light 'cool''s XML position"),
    (dict(light_boxes={"cool": [[300, 420], [356, 470]]}), "scene.light_boxes.cool must be [[x0,y0,z0],[x1,y1,z1]]"),
    (dict(light_boxes={"cool": COOL}, light_box=[[220, 400, 200], [340, 480, 360]]),
     "scene.light_boxes of ['cool'] leave scene.light_box"),
    (dict(light_boxes={"cool": COOL}, movable_lights=["warm"]), "movable light(s) ['warm'] have no box"),
])
def test_refusals_inone_line(mi, two_point, tmp_path, kw, words):
    with pytest.raises(SceneError) as e:
        load_points(mi, copy_without_sidecar(tmp_path, two_point), **CAMERA, **kw)
    assert words in one_line(e)


def test_the_shared_box_is_kept_when_it_holds_the_boxes(mi, two_point):
    """With the sidecar's light box (which holds cool's box and warm), the training region is that box:
    the model of the shared box, each light still confined to its own."""
    shared = load_points(mi, two_point, movable_lights=["cool"])
    own = load_points(mi, two_point, light_boxes={"cool": COOL})
    np.testing.assert_array_equal(shared.light_box, own.light_box)
    np.testing.assert_array_equal(shared.light_box, BOX)
    assert shared.point_lights[1].box is None and own.point_lights[1].box is not None


def test_every_light_on_renders_the_file_with_the_lights_placed_there(mi, two_point, tmp_path):
    """The scene with every light on at a frame's positions (``lit_for_mitsuba``) against the file
    written with the lights at those positions (no light box: fixed lights, Mitsuba's own): the same
    seed traces the same paths, so full radiance agrees to float rounding (1e-4 relative of the image's
    mean); afterwards the scene holds the unit carrier alone again (its direct render unchanged). The
    renderer's direct light of that frame (exact per light) against Mitsuba's direct at 256 spp:
    relMSE at the image's scale < 2e-3 (the emitter-selection noise of the two-light render)."""
    from frames.metrics import relmse
    from rrf.scene.gbuffer import direct_light, trace_gbuffer
    from rrf.scene.point_lights import frame_lights, lit_for_mitsuba
    from rrf.scene.reference import render_reference

    sc = load_points(mi, two_point, light_boxes={"cool": COOL})
    cam = make_camera((278.0, 273.0, -760.0), (278.0, 273.0, 280.0), (0.0, 1.0, 0.0), 40.0, 16, 16)
    before = render_reference(sc, cam, 16, seed=5)
    moved = [[305.0, 425.0, 290.0]]
    with lit_for_mitsuba(sc, moved):
        assert sc.lights_on is not None
        on = render_reference(sc, cam, 256, seed=9)
    assert sc.lights_on is None
    text = two_point.read_text().replace('x="330" y="440" z="320"', 'x="305" y="425" z="290"')
    placed = load_points(mi, copy_without_sidecar(tmp_path, two_point, "placed.xml", text), **CAMERA)
    ref = render_reference(placed, cam, 256, seed=9)
    scale = float(ref.full.mean())
    np.testing.assert_allclose(on.full, ref.full, rtol=1e-4, atol=1e-4 * scale)
    after = render_reference(sc, cam, 16, seed=5)
    np.testing.assert_array_equal(after.full, before.full)
    view = trace_gbuffer(sc, cam)
    hit = view.gbuffer.hit
    L, C = frame_lights(sc, moved)
    from rrf.realtime.renderer import _direct_over_lights

    ours = _direct_over_lights(sc, view, L, C, direct_light, (16, 16, 3))
    s = 1.0 / float(ref.direct[hit].mean())
    assert relmse(s * ours[hit], s * ref.direct[hit]) < 2e-3


def test_one_launch_trace_refuses_several_point_lights(mi, two_point):
    """The B-frames' one-launch trace lights a state by one point light: it refuses the scene, and the
    re-render traces frame by frame (sequence.run.RerenderFallback)."""
    from rrf.realtime.renderer import one_launch_refusal

    sc = load_points(mi, two_point, light_boxes={"cool": COOL})
    cam = make_camera((278.0, 273.0, -760.0), (278.0, 273.0, 280.0), (0.0, 1.0, 0.0), 40.0, 8, 8)
    assert "not one movable point light alone" in one_launch_refusal(sc, [(cam, np.array([[310.0, 430, 300]]), {})])


def test_both_lights_on_is_the_sum_of_each_unit_light_times_its_intensity(mi, two_point):
    """What the renderer's combination relies on, with Mitsuba's own emitters at a moved position:
    the indirect light with every light on (``lights_on``) equals the sum over lights of the unit
    carrier's indirect light at each position times that light's intensity, within Monte Carlo noise:
    relMSE (at the image's scale) of the sum against the both-on render below 3x that of two both-on
    renders with independent seeds (the noise of one render against another, 256 spp each), and the
    per-channel image means within 3x those two renders' gap plus 1 % (measured: 1-2 % apart)."""
    from frames.metrics import relmse
    from rrf.scene.point_lights import frame_lights, lights_on
    from rrf.scene.reference import render_reference

    sc = load_points(mi, two_point, light_boxes={"cool": COOL})
    cam = make_camera((278.0, 273.0, -760.0), (278.0, 273.0, 280.0), (0.0, 1.0, 0.0), 40.0, 16, 16)
    L, C = frame_lights(sc, [[345.0, 465.0, 350.0]])
    with lights_on(sc, L, C):
        a = render_reference(sc, cam, 256, seed=1).indirect
        b = render_reference(sc, cam, 256, seed=2).indirect
    home = np.array(sc.light_position)
    total = np.zeros_like(a)
    try:
        for k in range(len(L)):
            sc.set_light(L[k])
            total += render_reference(sc, cam, 256, seed=10 + k).indirect * C[k].astype(np.float32)
    finally:
        sc.set_light(home)
    s = 1.0 / float(a.mean())
    noise = relmse(s * a, s * b)
    assert noise > 0
    assert relmse(s * total, s * a) < 3.0 * noise, (relmse(s * total, s * a), noise)
    # and the image means per channel (far less noisy): within 3x the two both-on renders' difference
    mean_gap = np.abs(total.mean((0, 1)) - a.mean((0, 1)))
    seed_gap = np.abs(b.mean((0, 1)) - a.mean((0, 1)))
    assert (mean_gap <= 3.0 * seed_gap + 0.01 * a.mean((0, 1))).all(), (mean_gap, seed_gap)


def test_reference_cache_keys_the_lights_that_are_on(mi, two_point):
    """A cached reference made with every light on is keyed by their positions and intensities: the
    same camera with the carrier alone, or with cool elsewhere, names another file."""
    from rrf.scene.point_lights import lit_for_mitsuba
    from rrf.scene.reference_cache import reference_key

    sc = load_points(mi, two_point, light_boxes={"cool": COOL})
    cam = make_camera((278.0, 273.0, -760.0), (278.0, 273.0, 280.0), (0.0, 1.0, 0.0), 40.0, 8, 8)
    alone = reference_key(sc, cam, 16, 1)
    with lit_for_mitsuba(sc, [[310.0, 430.0, 300.0]]):
        here = reference_key(sc, cam, 16, 1)
    with lit_for_mitsuba(sc, [[320.0, 430.0, 300.0]]):
        there = reference_key(sc, cam, 16, 1)
    assert len({alone, here, there}) == 3 and reference_key(sc, cam, 16, 1) == alone
