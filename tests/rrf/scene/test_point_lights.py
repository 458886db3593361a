"""Several point lights under one light box (rrf.scene.point_lights): the carrier at unit intensity,
the others off while the model's data is made; a frame's direct light exact per light (against
Mitsuba's direct-only render of the scene with all its lights), its indirect light the sum of the
model at each light times its intensity; one-line refusals."""
from __future__ import annotations

import numpy as np
import pytest

from rrf.scene.camera import make_camera
from rrf.scene.validation import SceneError
from tests.rrf.scene.point_light_scenes import BOX, copy_without_sidecar, load_points, one_line

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _cam(width=32, height=32):
    return make_camera((278.0, 273.0, -760.0), (278.0, 273.0, 280.0), (0.0, 1.0, 0.0), 40.0, width, height)


def test_lights_are_read_and_only_the_unit_carrier_is_on(mi, two_point):
    sc = load_points(mi, two_point, light_box=BOX, movable_lights=["cool"])
    assert [(s.name, s.movable) for s in sc.point_lights] == [("warm", False), ("cool", True)]
    np.testing.assert_allclose([s.position for s in sc.point_lights], [[230, 450, 250], [330, 440, 320]])
    np.testing.assert_allclose([s.intensity for s in sc.point_lights], [[80000, 55000, 18000], [25000, 35000, 60000]])
    assert not sc.fixed_lights and not sc.lit_beside
    np.testing.assert_array_equal(sc.light_intensity, [1, 1, 1])
    np.testing.assert_allclose(sc.light_position, [230, 450, 250])
    # the scene as loaded holds one unit light, the only one Mitsuba samples (the other's sampling
    # weight is 0): its direct render, every sample exact, equals ours at that light (float rounding)
    from rrf.scene.gbuffer import render_gbuffer
    from rrf.scene.reference import render_reference

    g, ours = render_gbuffer(sc, _cam(16, 16))
    ref = render_reference(sc, _cam(16, 16), 16, seed=1)
    scale = float(ref.direct[g.hit].max())
    assert scale > 0
    np.testing.assert_allclose(ours[g.hit], ref.direct[g.hit], rtol=1e-4, atol=1e-6 * scale)
    assert ref.indirect[g.hit].mean() > 0.01 * ref.direct[g.hit].mean()  # the unit light's indirect: the training target


def test_direct_of_two_lights_is_mitsubas_and_the_sum_of_each(mi, two_point, tmp_path):
    """Our direct light of the frame (one shadow ray per light, summed over the light set) against
    Mitsuba's direct-only render of the file with both lights on (no light box: fixed lights, 256
    spp of its emitter sampling; relMSE at the image's scale 2e-3, measured 9.6e-4: that render's noise
    over which light it picks), and equal to the sum of each light alone to 1e-6 relative."""
    from frames.metrics import relmse
    from rrf.realtime.renderer import _direct_over_lights, scene_light_set
    from rrf.scene.gbuffer import direct_light, trace_gbuffer
    from rrf.scene.reference import render_reference

    sc = load_points(mi, two_point, light_box=BOX)
    cam = _cam()
    view = trace_gbuffer(sc, cam)
    L, C = scene_light_set(sc)
    both = _direct_over_lights(sc, view, L, C, direct_light, (32, 32, 3))
    each = sum(_direct_over_lights(sc, view, L[k:k + 1], C[k:k + 1], direct_light, (32, 32, 3)) for k in range(2))
    np.testing.assert_allclose(both, each, rtol=1e-6, atol=1e-6 * float(both.max()))
    fixed = load_points(mi, copy_without_sidecar(tmp_path, two_point, "fixed.xml"), camera_box=[[278, 273, -760]] * 2, target_box=[[278, 273, 280]] * 2)
    assert fixed.fixed_lights
    ref = render_reference(fixed, cam, 256, seed=3).direct
    hit = view.gbuffer.hit
    assert hit.mean() > 0.9
    s = 1.0 / float(ref[hit].mean())  # relMSE at the image's own scale (its eps is absolute)
    err = relmse(s * both[hit], s * ref[hit])
    assert err < 2e-3, err
    np.testing.assert_allclose(both[hit].mean(0), ref[hit].mean(0), rtol=0.01)


def test_light_set_moves_only_the_movable_lights(mi, two_point):
    from rrf.realtime.renderer import scene_light_set

    sc = load_points(mi, two_point, light_box=BOX, movable_lights=["cool"])
    L, C = scene_light_set(sc, light=[300, 420, 300])
    np.testing.assert_allclose(L, [[230, 450, 250], [300, 420, 300]])
    L2, _ = scene_light_set(sc, lights=[[300, 420, 300]])
    np.testing.assert_array_equal(L, L2)
    np.testing.assert_allclose(C[1], [25000, 35000, 60000])
    for kw, words in ((dict(lights=[[1, 2, 3], [4, 5, 6]]), "1 movable point light(s) ['cool']"),
                      (dict(light=[1, 2, 3], lights=[[1, 2, 3]]), "not both"),
                      (dict(colors=[[1, 1, 1]]), "colours are the file's")):
        with pytest.raises(ValueError) as e:
            scene_light_set(sc, **kw)
        assert words in one_line(e)
    fixed = load_points(mi, two_point, light_box=BOX)
    with pytest.raises(ValueError) as e:
        scene_light_set(fixed, light=[1, 2, 3])
    assert "0 movable point light(s)" in one_line(e)


@pytest.mark.parametrize("kw, words", [
    (dict(light_box=[[200, 400, 200], [356, 445, 360]]), "point light 'warm' at [230.0, 450.0, 250.0] lies outside "
                                                         "scene.light_box [[200.0, 400.0, 200.0], [356.0, 445.0, 360.0]]"),
    (dict(light_box=BOX, movable_lights=["sun"]), "scene.movable_lights names ['sun'], not point emitters"),
])
def test_refusals_inone_line(mi, two_point, kw, words):
    with pytest.raises(SceneError) as e:
        load_points(mi, two_point, **kw)
    assert words in one_line(e)


def test_movable_lights_need_a_light_box_and_an_xml_scene(mi, two_point, tmp_path, scenes):
    from rrf.scene.load import load_scene

    with pytest.raises(SceneError) as e:
        load_points(mi, copy_without_sidecar(tmp_path, two_point, "fixed.xml"), camera_box=[[278, 273, -760]] * 2,
              target_box=[[278, 273, 280]] * 2, movable_lights=["cool"])
    assert "scene.movable_lights=['cool'] needs scene.light_box" in one_line(e)
    with pytest.raises(SceneError) as e:
        load_scene("cornell_box", movable_lights=["light"])
    assert "scene.movable_lights is for XML scenes" in one_line(e)


def test_several_points_beside_an_area_light_are_refused(mi, tmp_path, two_point):
    text = two_point.read_text().replace("</scene>", '<shape type="rectangle" id="panel"><transform name="to_world">'
                                         '<translate x="278" y="540" z="280"/></transform><emitter type="area">'
                                         '<rgb name="radiance" value="1"/></emitter></shape></scene>')
    xml = copy_without_sidecar(tmp_path, two_point, "mixed.xml", text)
    with pytest.raises(SceneError) as e:
        load_points(mi, xml, light_box=BOX, camera_box=[[278, 273, -760]] * 2, target_box=[[278, 273, 280]] * 2)
    assert "2 point lights under scene.light_box beside fixed ['AreaLight']" in one_line(e)
