"""The scene's own lights (rrf.scene.lights): descriptions, fixed-lights scenes without a light box,
direct light exact for delta lights and converging to Mitsuba's for sampled ones, still views
identical, targets that keep an emitter's own radiance out of the indirect light, one-line refusals."""
from __future__ import annotations

import numpy as np
import pytest

from rrf.scene.camera import make_camera
from rrf.scene.validation import SceneError

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(scope="module")
def light_dir(data_dir):
    return data_dir / "scenes" / "lights"


def _load(mi, path, **boxes):
    from rrf.scene.load import load_scene

    if not mi.variant().startswith("llvm"):
        pytest.skip("fixed lights need a vectorised Mitsuba variant")
    return load_scene("xml", str(path), **boxes)


def _view(scene, width=24, height=24, fov=None):
    d = scene.defaults
    return make_camera(d.camera_origin, d.camera_target, d.camera_up, fov or d.camera_fov, width, height)


def _one_line(exc) -> str:
    msg = str(exc.value)
    assert msg and "\n" not in msg
    return msg


def test_descriptions_of_the_light_scenes(mi, light_dir):
    """Every emitter with its kind and shape; all fixed; a degenerate light box at the placeholder."""
    from rrf.scene.lights import FIXED_LIGHTS_POSITION

    cases = {"cornell_mm": [("area", "luminaire", "mesh")], "window_env": [("envmap", "emitter_0", None)],
             "two_area": [("area", "ceiling_panel", "rectangle"), ("area", "wall_panel", "rectangle")]}
    for name, want in cases.items():
        sc = _load(mi, light_dir / f"{name}.xml")
        assert [(lt.kind, lt.name, lt.shape) for lt in sc.lights] == want
        assert sc.fixed_lights and not any(lt.movable for lt in sc.lights)
        np.testing.assert_array_equal(sc.light_box, [FIXED_LIGHTS_POSITION] * 2)
        np.testing.assert_array_equal(sc.light_position, FIXED_LIGHTS_POSITION)


def test_the_point_light_scene_keeps_its_movable_light(scenes):
    sc = scenes("cornell_box")
    assert not sc.fixed_lights and [(lt.kind, lt.movable) for lt in sc.lights] == [("point", True)]


def test_a_fixed_light_cannot_move(mi, light_dir):
    sc = _load(mi, light_dir / "cornell_mm.xml")
    sc.set_light(sc.light_position)  # where it is: nothing to do
    with pytest.raises(SceneError) as e:
        sc.set_light([100.0, 200.0, 300.0])
    assert "has no movable light" in _one_line(e)


def test_still_view_renders_identically_and_pattern_is_stratified(mi, light_dir):
    from rrf.scene.gbuffer import render_gbuffer
    from rrf.scene.lights import stratified_samples

    sc = _load(mi, light_dir / "two_area.xml")
    cam = _view(sc)
    _, a = render_gbuffer(sc, cam)
    _, b = render_gbuffer(sc, cam)
    np.testing.assert_array_equal(a, b)
    u = stratified_samples(np.arange(5), 8, 3).reshape(5, 8, 2)
    assert (u >= 0).all() and (u < 1).all()
    for p in range(5):  # one point per stratum of x, whatever the pixel's shift
        assert sorted(np.floor(u[p, :, 0] * 8).astype(int).tolist()) == list(range(8))
    np.testing.assert_array_equal(u, stratified_samples(np.arange(5), 8, 3).reshape(5, 8, 2))
    assert not np.array_equal(u[0], u[1])


def _glossy_window(light_dir, tmp_path):
    """window_env with its floor and plaster a two-lobe rough plastic (the BSDF sample picks a lobe)."""
    import shutil

    for f in ("window_env.boxes.json", "sky.exr"):
        shutil.copy(light_dir / f, tmp_path / f)
    xml = (light_dir / "window_env.xml").read_text()
    for old, value in (('<bsdf type="diffuse" id="plaster">', "0.7, 0.68, 0.65"), ('<bsdf type="diffuse">', "0.45, 0.35, 0.25")):
        tag = old.replace("diffuse", "roughplastic", 1)
        xml = xml.replace(f'{old}<rgb name="reflectance" value="{value}"/>',
                          f'{tag}<float name="alpha" value="0.2"/><rgb name="diffuse_reflectance" value="{value}"/>', 1)
    assert xml.count("roughplastic") == 2
    path = tmp_path / "window_env.xml"
    path.write_text(xml)
    return path


@pytest.mark.parametrize("name", ["glossy_window", "two_area"])
def test_a_subset_of_pixels_gets_the_whole_frames_direct_light(mi, light_dir, tmp_path, name):
    """A pixel's samples (emitter, BSDF, lobe pick) depend on the pixel alone, so a B-frame's re-render
    of some pixels gives them the whole frame's values: an area light on diffuse walls, and an
    environment through a window onto two-lobe rough plastic (emitter and BSDF samples by MIS)."""
    from rrf.scene.gbuffer import direct_light, trace_gbuffer

    path = _glossy_window(light_dir, tmp_path) if name == "glossy_window" else light_dir / f"{name}.xml"
    sc = _load(mi, path)
    cam = _view(sc, 16, 16)
    whole = direct_light(sc, trace_gbuffer(sc, cam)).reshape(-1, 3)
    pixels = np.arange(5, 256, 9)
    sub = direct_light(sc, trace_gbuffer(sc, cam, pixels=pixels)).reshape(-1, 3)
    assert np.abs(whole[pixels]).max() > 0
    np.testing.assert_allclose(sub[pixels], whole[pixels], rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("name, spp, tol", [("cornell_mm", 16, 0.004), ("two_area", 16, 0.004), ("window_env", 64, 0.02)])
def test_sampled_direct_converges_to_mitsubas(mi, light_dir, name, spp, tol):
    """Against Mitsuba's direct-only render (path tracer max_depth=2, 1024 spp): the per-pixel
    relMSE at ``spp`` shadow samples stays under ``tol`` (measured: 1.5e-4, 1.6e-4 at 16 spp; the
    window through its sidecar's portal 0.0009 at 64 spp, most of it the reference's own noise;
    tests/rrf/scene/test_portals.py has it without), and the mean over pixels agrees within 1 %."""
    from frames.metrics import relmse
    from rrf.scene.gbuffer import trace_gbuffer, direct_light
    from rrf.scene.reference import render_reference

    sc = _load(mi, light_dir / f"{name}.xml")
    sc.direct_spp = sc.environment_spp = spp
    cam = _view(sc, 32, 32)
    view = trace_gbuffer(sc, cam)
    ours = direct_light(sc, view)
    ref = render_reference(sc, cam, 1024, seed=3).direct
    hit = view.gbuffer.hit
    assert hit.mean() > 0.9
    assert relmse(ours[hit], ref[hit]) < tol
    np.testing.assert_allclose(ours[hit].mean(0), ref[hit].mean(0), rtol=0.01)


def test_several_point_lights_are_exact(mi, data_dir):
    """Two fixed point lights: the direct image is each light's exact (one shadow ray), their sum, and
    equals Mitsuba's direct-only render up to its sampling of which light (1024 spp)."""
    from frames.metrics import relmse
    from rrf.scene.gbuffer import render_gbuffer
    from rrf.scene.reference import render_reference

    sc = _load(mi, data_dir / "two_point_lights.xml", camera_box=[[-0.2, 1.5, 1.2], [0.2, 1.7, 1.6]],
               target_box=[[-0.1, 0.0, -0.1], [0.1, 0.0, 0.1]])
    assert [lt.kind for lt in sc.lights] == ["point", "point"]
    cam = make_camera((0.0, 1.6, 1.4), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 60.0, 24, 24)
    g, ours = render_gbuffer(sc, cam)
    ref = render_reference(sc, cam, 1024, seed=1).direct
    hit = g.hit
    # exact for delta lights: the independent Mitsuba estimate only differs by its own noise
    assert relmse(ours[hit], ref[hit]) < 2e-3
    # the sum of the two lights' own images, light by light (Lambert: I cos / r^2 * albedo / pi)
    p = g.position[hit].astype(np.float64)
    expect = np.zeros(len(p))
    for lp in ((0.0, 1.0, 0.0), (1.0, 1.0, 0.0)):
        d = np.asarray(lp) - p
        r2 = (d * d).sum(1)
        expect += d[:, 1] / np.sqrt(r2) / r2 * 0.5 / np.pi
    np.testing.assert_allclose(ours[hit][:, 0], expect, rtol=2e-4)


def test_emitter_seen_directly_is_direct_not_indirect(mi, light_dir):
    """A pixel on the Cornell luminaire: the renderer's direct holds its radiance (17, 12, 4), and
    the training target (indirect = path(-1) - path(2), same seed) holds only what the luminaire's
    own BSDF reflects, far below its emission."""
    from rrf.scene.gbuffer import render_gbuffer
    from rrf.scene.training_data import View, view_samples

    sc = _load(mi, light_dir / "cornell_mm.xml")
    cam = make_camera((278.0, 273.0, -800.0), (278.0, 548.0, 280.0), (0.0, 1.0, 0.0), 12.0, 16, 16)
    g, direct = render_gbuffer(sc, cam)
    on = g.object_id == sc.object_index("luminaire")
    assert on.sum() >= 4
    np.testing.assert_allclose(direct[on].mean(0), [17.0, 12.0, 4.0], rtol=1e-5)
    s = view_samples(sc, View(np.asarray(sc.light_position), cam, 0, 0), 64, seed=5)
    target = s["target"][on.reshape(-1)[s["pixel"]]]
    assert len(target) == on.sum() and target.max() < 0.1 * 4.0 and target.mean() > 0  # 4: the emission's smallest channel


def test_refused_emitter_type_one_line(mi, tmp_path):
    xml = tmp_path / "projector.xml"
    xml.write_text('<scene version="3.0.0"><shape type="rectangle" id="floor"><bsdf type="diffuse"/></shape>'
                   '<emitter type="directionalarea" id="odd"/>'
                   '</scene>')
    text = xml.read_text().replace('<emitter type="directionalarea" id="odd"/>',
                                   '<shape type="disk" id="disk"><emitter type="directionalarea" id="odd">'
                                   '<rgb name="radiance" value="1"/></emitter></shape>')
    xml.write_text(text)
    with pytest.raises(SceneError) as e:
        _load(mi, xml, camera_box=[[0, 1, 1], [0, 1, 1]], target_box=[[0, 0, 0], [0, 0, 0]])
    msg = _one_line(e)
    assert "emitter 'odd' is a DirectionalArea" in msg and "cannot model" in msg and "projector.xml" in msg


def test_a_light_box_still_needs_the_one_point_light(mi, light_dir):
    with pytest.raises(SceneError) as e:
        _load(mi, light_dir / "cornell_mm.xml", light_box=[[250, 400, 250], [300, 450, 300]])
    msg = _one_line(e)
    assert "no point emitter" in msg and "without scene.light_box" in msg


def test_a_movable_area_light_moves_with_its_shape(mi, light_dir):
    """An area light on a declared movable shape: its pose is a model input (pose attribute) and its
    direct light is sampled where the pose puts it, matching Mitsuba's direct-only render there
    (512 spp; measured relMSE 9.6e-4 at 4 shadow samples)."""
    from frames.metrics import relmse
    from rrf.scene.gbuffer import render_gbuffer
    from rrf.scene.lights import with_movable_shapes
    from rrf.scene.poses import attribute_names, declare, set_poses
    from rrf.scene.reference import render_reference

    sc = _load(mi, light_dir / "two_area.xml")
    declare(sc, [{"object": "wall_panel", "translation": [[0, -0.5, -0.5], [0, 0.5, 1.0]], "angle": [0, 0]}])
    assert attribute_names(sc) == ["pose_wall_panel"]
    assert [lt.movable for lt in with_movable_shapes(sc.lights, sc.movable)] == [False, True]
    assert sc.fixed_lights  # no light position input: the pose is
    cam = make_camera((0, 1.2, 2.0), (0, 0.7, -1.0), (0, 1, 0), 60, 24, 24)
    _, before = render_gbuffer(sc, cam)
    set_poses(sc, {"wall_panel": ([0, 0.3, 0.9], 0.0)})
    try:
        g, moved = render_gbuffer(sc, cam)
        ref = render_reference(sc, cam, 512, seed=2).direct
    finally:
        sc.reset_poses()
    hit = g.hit
    assert np.abs(moved - before).mean() > 1e-3
    assert relmse(moved[hit], ref[hit]) < 4e-3
    np.testing.assert_allclose(moved[hit].mean(0), ref[hit].mean(0), rtol=0.01)


@pytest.mark.parametrize("fname, kind", [("point_beside_area.xml", "area"), ("point_beside_constant.xml", "constant")])
def test_a_movable_point_light_beside_fixed_emitters(mi, data_dir, fname, kind):
    """With a light box the one point light moves (the model's light input) and the other emitters
    stay: the direct light is all of them, and follows the point light, matching Mitsuba's
    direct-only render at each light position (the point light exact, the fixed one sampled)."""
    from frames.metrics import relmse
    from rrf.scene.gbuffer import render_gbuffer
    from rrf.scene.reference import render_reference

    boxes = dict(light_box=[[-0.5, 1.2, 0.3], [0.5, 1.8, 1.2]], camera_box=[[-0.5, 1.0, 1.4], [0.5, 1.4, 3.0]],
                 target_box=[[-0.3, 0.0, -0.3], [0.3, 0.5, 0.3]])
    sc = _load(mi, data_dir / "scenes" / fname, **boxes)
    assert [(lt.kind, lt.movable) for lt in sc.lights] == [(kind, False), ("point", True)] or \
        [(lt.kind, lt.movable) for lt in sc.lights] == [("point", True), (kind, False)]
    assert not sc.fixed_lights and sc.lit_beside
    sc.direct_spp = sc.environment_spp = 16
    cam = make_camera((0.0, 1.2, 2.2), (0.0, 0.2, 0.0), (0.0, 1.0, 0.0), 50.0, 20, 20)
    images = []
    for light in ([-0.4, 1.3, 0.4], [0.4, 1.7, 1.1]):
        sc.set_light(light)
        g, ours = render_gbuffer(sc, cam)
        ref = render_reference(sc, cam, 1024, seed=4).direct
        hit = g.hit
        assert relmse(ours[hit], ref[hit]) < 5e-3
        np.testing.assert_allclose(ours[hit].mean(0), ref[hit].mean(0), rtol=0.01)
        images.append(ours)
    assert np.abs(images[0] - images[1]).mean() > 1e-3


def test_a_fixed_spot_light_is_exact(mi, data_dir):
    """Without a light box a spot light renders as placed: one shadow ray per pixel, equal to Mitsuba's
    direct-only render up to that render's own noise (a delta light: nothing to sample), the cone's
    edge included."""
    from frames.metrics import relmse
    from rrf.scene.gbuffer import render_gbuffer
    from rrf.scene.reference import render_reference

    sc = _load(mi, data_dir / "scenes" / "refused_spot.xml", camera_box=[[-0.5, 1.0, 1.4], [0.5, 1.4, 3.0]],
               target_box=[[-0.3, 0.0, -0.3], [0.3, 0.5, 0.3]])
    assert [(lt.kind, lt.movable) for lt in sc.lights] == [("spot", False)]
    cam = make_camera((0.0, 1.2, 2.2), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 60.0, 24, 24)
    g, ours = render_gbuffer(sc, cam)
    ref = render_reference(sc, cam, 256, seed=2).direct
    hit = g.hit
    assert (ours[hit].max(1) == 0).any() and (ours[hit].max(1) > 0).any()  # inside and outside the cone
    assert relmse(ours[hit], ref[hit]) < 1e-6


def test_the_sample_loop_sums_like_a_python_loop(mi):
    """lights._sample_loop (one symbolic loop) against the same sums unrolled in Python and in numpy:
    per lane, the sum over j < count of a gathered value and of its square where it exceeds 0.5."""
    if not mi.variant().startswith("llvm"):
        pytest.skip("symbolic loops need a vectorised Mitsuba variant")
    import drjit as dr

    from rrf.scene.lights import _sample_loop

    rng = np.random.default_rng(5)
    width, count = 37, 7
    table = rng.random(width * count).astype(np.float32)
    values = mi.Float(table)
    row = dr.arange(mi.UInt32, width) * count

    def step(j, a, b):
        v = dr.gather(mi.Float, values, row + j)
        return a + v, b + dr.select(v > 0.5, v * v, 0.0)

    a, b = _sample_loop(mi, count, step, (mi.Float, mi.Float), width)
    ua, ub = mi.Float(0.0), mi.Float(0.0)
    for j in range(count):
        ua, ub = step(mi.UInt32(j), ua, ub)
    t = table.reshape(width, count)
    np.testing.assert_array_equal(np.array(a), np.array(ua))
    np.testing.assert_array_equal(np.array(b), np.array(ub))
    np.testing.assert_allclose(np.array(a), t.sum(1), rtol=1e-6)
    np.testing.assert_allclose(np.array(b), np.where(t > 0.5, t * t, 0).sum(1), rtol=1e-6)
