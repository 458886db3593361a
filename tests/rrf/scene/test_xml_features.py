"""Scene features as users write them (tests/data/scenes: one small XML scene per feature).

Supported features: the G-buffer hits what Mitsuba's own rays hit, every hit maps to an object, and
the direct light equals Mitsuba's path tracer at max_depth 2 through the same pixel-centre rays (a
point light: no Monte Carlo noise). Refused features: one line naming what is refused. Instances:
own ids, materials, poses, training samples and rendered pixels. The XML fingerprint covers every
file the scene references.
"""
from __future__ import annotations

import dataclasses
import hashlib
import shutil

import numpy as np
import pytest

from rrf.scene.camera import make_camera, mitsuba_sensor_dict, primary_rays
from rrf.scene.gbuffer import render_gbuffer
from rrf.scene.load import SceneError, load_scene, referenced_files, xml_fingerprint
from rrf.scene.reference import trace_paths

BOXES = dict(
    light_box=[[-0.5, 1.2, 0.3], [0.5, 1.8, 1.2]],
    camera_box=[[-0.5, 1.0, 1.4], [0.5, 1.4, 3.0]],
    target_box=[[-0.3, 0.0, -0.3], [0.3, 0.5, 0.3]],
)

#: scene file -> the objects it must hold (all visible from CAMERA)
SUPPORTED = {
    "instances.xml": ["floor", "crate-a", "crate-b", "lamp-1/lamp-post", "lamp-1/lamp-shade"],
    "mesh_obj.xml": ["floor", "box"],
    "mesh_ply.xml": ["floor", "wedge"],
    "include.xml": ["floor", "included-box"],
    "textured.xml": ["floor", "rug", "exr-panel", "ball"],
    "normal_bump.xml": ["floor", "normal-panel", "bump-panel"],
    "materials.xml": ["floor", "twosided-panel", "mirror-ball", "aniso-ball", "plastic-cube", "blend-cube"],
    "primitives.xml": ["floor", "ellipsoid", "cylinder", "disk", "cuboid"],
    "own_sensor.xml": ["floor", "block"],
}


@pytest.fixture(scope="module")
def scene_dir(data_dir):
    return data_dir / "scenes"


def _camera(width=16, height=16):
    return make_camera((0.0, 1.0, 1.6), (0.0, 0.2, 0.0), (0.0, 1.0, 0.0), 50.0, width, height)


def _mitsuba_hits(mi, scene, cam) -> np.ndarray:
    """Mitsuba's own sensor rays through the pixel centres: which pixels hit anything."""
    W, H = cam.width, cam.height
    ii, jj = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
    film = np.stack([(jj.ravel() + 0.5) / W, (ii.ravel() + 0.5) / H]).astype(np.float32)
    sensor = mi.load_dict(mitsuba_sensor_dict(cam))
    ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f(*film), mi.Point2f(0.5, 0.5))
    return np.array(scene.mi_scene.ray_intersect(ray).is_valid(), bool).reshape(H, W)


def _one_line(exc) -> str:
    msg = str(exc.value)
    assert msg and "\n" not in msg
    return msg


@pytest.mark.parametrize("fname", list(SUPPORTED))
def test_supported_feature_matches_mitsuba_direct_light(mi, scene_dir, fname):
    sc = load_scene("xml", str(scene_dir / fname), **BOXES)
    assert sc.object_ids == SUPPORTED[fname]
    cam = _camera()
    g, direct = render_gbuffer(sc, cam)
    # every pixel Mitsuba sees a surface through is a shaded hit (no silent background)
    assert (g.hit == _mitsuba_hits(mi, sc, cam)).mean() > 0.97
    assert np.isfinite(direct).all()
    seen = {sc.object_ids[k] for k in np.unique(g.object_id[g.hit])}
    assert seen == set(SUPPORTED[fname]), seen
    o, d = primary_rays(cam)
    pt = trace_paths(sc, o, d, spp=1, seed=3, max_depth=2).reshape(direct.shape)
    close = np.isclose(direct, pt, rtol=1e-4, atol=1e-6).all(-1)
    assert (~close).sum() <= 2, f"{(~close).sum()} of {close.size} pixels differ"
    relmse = np.mean((direct - pt) ** 2 / (pt**2 + 0.01))
    assert relmse < 1e-10
    assert direct[g.hit].max() > 0.05


def test_bitmap_textures_give_their_texels(mi, scene_dir):
    """PNG (sRGB-decoded by Mitsuba) and EXR (linear) textures: every textured pixel's albedo is one texel."""
    sc = load_scene("xml", str(scene_dir / "textured.xml"), **BOXES)
    g, _ = render_gbuffer(sc, _camera(32, 32), with_direct=False)
    exr = g.diffuse[g.object_id == sc.object_index("exr-panel")].astype(np.float64)
    texels = np.array([[0.9, 0.2, 0.1], [0.1, 0.8, 0.2], [0.2, 0.3, 0.9], [0.7, 0.7, 0.7]])
    dist = np.abs(exr[:, None] - texels[None]).max(-1)
    assert len(exr) >= 8 and (dist.min(1) < 1e-6).all() and len(set(dist.argmin(1))) == 4
    srgb = lambda c: np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)  # noqa: E731
    rug = g.diffuse[g.object_id == sc.object_index("rug")].astype(np.float64)
    checker = srgb(np.array([[200, 190, 160], [40, 60, 110]]) / 255.0)
    dist = np.abs(rug[:, None] - checker[None]).max(-1)
    assert len(rug) >= 8 and (dist.min(1) < 1e-3).all() and len(set(dist.argmin(1))) == 2


def test_material_attributes_of_modelled_bsdfs(mi, scene_dir):
    sc = load_scene("xml", str(scene_dir / "materials.xml"), **BOXES)
    k = {o: sc.object_index(o) for o in sc.object_ids}
    assert sc.glossy.tolist() == [False, False, True, True, True, True]
    assert sc.roughness[k["mirror-ball"]] == 0.0 and not sc.has_diffuse[k["mirror-ball"]]
    np.testing.assert_allclose(sc.roughness[k["aniso-ball"]], np.sqrt(0.1 * 0.3), rtol=1e-6)  # geometric mean
    shapes = {sh.id(): sh for sh in sc.mi_scene.shapes()}
    eta = float(np.array(mi.traverse(shapes["plastic-cube"].bsdf())["eta"]).ravel()[0])
    f0 = float(np.array(mi.fresnel(mi.Float(1.0), mi.Float(eta))[0]).ravel()[0])  # Mitsuba's Fresnel at normal incidence
    np.testing.assert_allclose(sc.specular[k["plastic-cube"]], f0, rtol=1e-5)
    # blendbsdf, weight 0.4 of a rough plastic: 0.4 of its specular albedo, its roughness
    np.testing.assert_allclose(sc.specular[k["blend-cube"]], 0.4 * sc.specular[k["plastic-cube"]], rtol=1e-5)
    np.testing.assert_allclose(sc.roughness[k["blend-cube"]], 0.15, rtol=1e-6)
    g, _ = render_gbuffer(sc, _camera(32, 32), with_direct=False)
    np.testing.assert_allclose(g.diffuse[g.object_id == k["twosided-panel"]], np.broadcast_to([0.8, 0.2, 0.6], (int((g.object_id == k["twosided-panel"]).sum()), 3)), rtol=1e-6)
    np.testing.assert_allclose(g.diffuse[g.object_id == k["mirror-ball"]], 0.0)
    # Mitsuba's blend mixes the diffuse albedo with the weight: (1 - 0.4) * 0.8 ... + 0.4 * 0.5
    blend = g.diffuse[g.object_id == k["blend-cube"]]
    np.testing.assert_allclose(blend, np.broadcast_to(0.6 * np.array([0.8, 0.6, 0.2]) + 0.4 * 0.5, blend.shape), rtol=1e-5)


# ---- instances --------------------------------------------------------------------------------


def _inside(pos, bbox, pad=1e-4):
    return ((pos >= bbox[0] - pad) & (pos <= bbox[1] + pad)).all(-1)


def test_instances_own_ids_materials_and_positions(mi, scene_dir):
    sc = load_scene("xml", str(scene_dir / "instances.xml"), **BOXES)
    g, direct = render_gbuffer(sc, _camera(32, 32))
    a, b = sc.object_index("crate-a"), sc.object_index("crate-b")
    post, shade = sc.object_index("lamp-1/lamp-post"), sc.object_index("lamp-1/lamp-shade")
    # ids checked geometrically: each instance's pixels lie inside its own bounding box only
    for k, oid in ((a, "crate-a"), (b, "crate-b")):
        m = g.object_id == k
        assert m.sum() >= 5
        assert _inside(g.position[m], sc.object_bbox(oid)).all()
        other = "crate-b" if oid == "crate-a" else "crate-a"
        assert not _inside(g.position[m], sc.object_bbox(other)).any()
        np.testing.assert_allclose(g.diffuse[m], np.broadcast_to([0.7, 0.3, 0.2], g.diffuse[m].shape), rtol=1e-6)
        np.testing.assert_allclose(g.roughness[m], 0.2, rtol=1e-6)
        assert (direct[m].max(-1) > 0).mean() > 0.5  # lit, not black
    # a two-shape group: one object per shape, each with its own material
    np.testing.assert_allclose(g.diffuse[g.object_id == shade], np.broadcast_to([0.2, 0.6, 0.3], (int((g.object_id == shade).sum()), 3)), rtol=1e-6)
    assert (g.diffuse[g.object_id == post] == 0).all() and not sc.has_diffuse[post]  # copper: no diffuse albedo
    np.testing.assert_allclose(g.roughness[g.object_id == post], 0.25, rtol=1e-6)
    # the direct light of instanced pixels equals Mitsuba's there too
    o, d = primary_rays(_camera(32, 32))
    pt = trace_paths(sc, o, d, spp=1, seed=0, max_depth=2).reshape(direct.shape)
    inst = np.isin(g.object_id, [a, b, post, shade])
    np.testing.assert_allclose(direct[inst], pt[inst], rtol=1e-4, atol=1e-6)


def test_instances_move_as_units(mi, scene_dir):
    from rrf.scene.motion import State, apply_state, object_pivot

    sc = load_scene("xml", str(scene_dir / "instances.xml"), **BOXES)
    cam = _camera(32, 32)
    g0, _ = render_gbuffer(sc, cam)
    bb_a, bb_b = sc.object_bbox("crate-a"), sc.object_bbox("crate-b")
    M = np.eye(4)
    M[:3, 3] = [0.0, 0.0, 0.3]
    sc.set_pose("crate-a", M)
    np.testing.assert_allclose(sc.object_bbox("crate-a"), bb_a + [0.0, 0.0, 0.3], atol=1e-5)
    np.testing.assert_allclose(sc.object_bbox("crate-b"), bb_b, atol=1e-6)  # the other instance stays
    g1, _ = render_gbuffer(sc, cam)
    m = g1.object_id == sc.object_index("crate-a")
    assert _inside(g1.position[m], sc.object_bbox("crate-a")).all() and (g1.object_id != g0.object_id).any()
    # moving one shape of a group instance moves the whole instance (its shapes are one rigid unit)
    sc.set_pose("lamp-1/lamp-shade", M)
    k = [sc.object_index("lamp-1/lamp-post"), sc.object_index("lamp-1/lamp-shade")]
    np.testing.assert_array_equal(sc.poses[k], [M, M])
    assert sc.handle_of("lamp-1/lamp-post") == "lamp-1"
    # motion states name a unit or an object; everything else goes back to rest
    apply_state(sc, State(cam, sc.light_position, {"lamp-1": M}))
    assert np.allclose(sc.poses[sc.object_index("crate-a")], np.eye(4)) and np.allclose(sc.poses[k], M)
    np.testing.assert_allclose(object_pivot(sc, "crate-b"), bb_b.mean(0), atol=1e-6)
    sc.reset_poses()
    g2, _ = render_gbuffer(sc, cam)
    np.testing.assert_array_equal(g2.object_id, g0.object_id)
    np.testing.assert_allclose(g2.position, g0.position, atol=1e-5)


def test_instances_in_training_samples(mi, scene_dir):
    from rrf.scene.training_data import View, view_samples

    sc = load_scene("xml", str(scene_dir / "instances.xml"), **BOXES)
    cam = _camera()
    g, _ = render_gbuffer(sc, cam)
    s = view_samples(sc, View(np.asarray(sc.light_position), cam, 0, 0), spp=2, seed=0)
    assert len(s["pixel"]) == int(g.hit.sum())
    crate = np.isin(g.object_id.reshape(-1)[s["pixel"]], [sc.object_index("crate-a"), sc.object_index("crate-b")])
    assert crate.sum() >= 3
    np.testing.assert_allclose(s["diffuse"][crate], np.broadcast_to([0.7, 0.3, 0.2], (int(crate.sum()), 3)), rtol=1e-6)
    assert np.isfinite(s["target"]).all() and s["target"][crate].max() > 0  # indirect light reaches the crates


@pytest.mark.slow
def test_instances_in_renderer(mi, scene_dir):
    """~12 s, mostly the JAX compile of the renderer."""
    from rrf.realtime.renderer import render_frame
    from tests.rrf.model.test_ensemble import _random_model

    sc = load_scene("xml", str(scene_dir / "instances.xml"), **BOXES)
    cam = _camera()
    _, direct = render_gbuffer(sc, cam)
    frame = render_frame(sc, _random_model(), cam, [sc.light_position])
    inst = np.isin(frame.gbuffer.object_id, [sc.object_index(o) for o in sc.object_ids if o != "floor"])
    np.testing.assert_allclose(frame.direct[inst], direct[inst], rtol=1e-5, atol=1e-7)
    assert (np.abs(frame.indirect[inst]).max(-1) > 0).all()  # predicted, not a background zero


def test_hit_that_maps_to_no_object_is_an_error(mi, scene_dir):
    """The old bug: instanced hits looked up by si.shape alone rendered black. Now an error."""
    sc = load_scene("xml", str(scene_dir / "instances.xml"), **BOXES)
    broken = dataclasses.replace(sc, instance_ids=np.zeros_like(sc.instance_ids))
    with pytest.raises(SceneError, match="map to no object") as e:
        render_gbuffer(broken, _camera())
    _one_line(e)


# ---- refused features ---------------------------------------------------------------------------


@pytest.mark.parametrize("fname, words", [
    ("refused_dielectric.xml", "shape 'thing' has BSDF dielectric: it transmits light"),
    ("refused_roughdielectric.xml", "shape 'thing' has BSDF roughdielectric: it transmits light"),
    ("refused_thindielectric.xml", "shape 'thing' has BSDF thindielectric: it transmits light"),
    ("refused_mask.xml", "shape 'thing' has BSDF mask: the G-buffer would record the cut-out surface"),
    ("refused_null.xml", "shape 'thing' has BSDF null"),
    ("refused_principled_transmission.xml", "shape 'thing' has BSDF principled with spec_trans > 0"),
    ("refused_twosided_mixed.xml", "shape 'thing' has BSDF twosided with different front and back"),
    ("refused_textured_roughness.xml", "shape 'thing' has BSDF roughconductor with a textured alpha"),
    ("refused_nested_instance.xml", "Nested instancing is not permitted"),
    ("refused_spot.xml", "no point emitter"),
])
def test_refused_feature_one_line_error(mi, scene_dir, fname, words):
    with pytest.raises(SceneError) as e:
        load_scene("xml", str(scene_dir / fname), **BOXES)
    msg = _one_line(e)
    assert words in msg and fname in msg, msg


def test_refused_bsdf_inside_an_instance_names_the_object(mi, scene_dir, tmp_path):
    text = (scene_dir / "instances.xml").read_text().replace(
        '<bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.6, 0.3"/></bsdf>', '<bsdf type="dielectric"/>')
    (tmp_path / "glass_lamp.xml").write_text(text)
    with pytest.raises(SceneError, match="shape 'lamp-1/lamp-shade' has BSDF dielectric") as e:
        load_scene("xml", str(tmp_path / "glass_lamp.xml"), **BOXES)
    _one_line(e)


# ---- fingerprint --------------------------------------------------------------------------------


def test_fingerprint_covers_referenced_files(mi, scene_dir, data_dir, tmp_path):
    work = tmp_path / "scenes"
    shutil.copytree(scene_dir, work)
    files = {f: xml_fingerprint(str(work / f)) for f in ("mesh_obj.xml", "include.xml", "textured.xml")}
    # the folder's place does not matter, only the files' names as written and their contents
    assert files == {f: xml_fingerprint(str(scene_dir / f)) for f in files}
    assert [n for n, _ in referenced_files(str(work / "include.xml"))] == ["parts/object.xml", "meshes/box.obj"]
    assert referenced_files(str(work / "include.xml"))[1][1] == str(work / "meshes" / "box.obj")
    # an XML file without references keeps the hash of its own bytes (runs trained before stay valid)
    two = data_dir / "two_boxes.xml"
    assert xml_fingerprint(str(two)) == "xml:" + hashlib.sha256(two.read_bytes()).hexdigest()[:16]

    def changed(edit_path, fnames):
        original = edit_path.read_bytes()
        edit_path.write_bytes(original + b"\n# edited\n" if edit_path.suffix != ".png" else original[:-12] + bytes(12))
        now = {f: xml_fingerprint(str(work / f)) for f in files}
        edit_path.write_bytes(original)
        assert {f: xml_fingerprint(str(work / f)) for f in files} == files  # restored
        return {f for f in files if now[f] != files[f]}

    assert changed(work / "meshes" / "box.obj", files) == {"mesh_obj.xml", "include.xml"}
    assert changed(work / "parts" / "object.xml", files) == {"include.xml"}
    assert changed(work / "textures" / "checker.png", files) == {"textured.xml"}


def test_old_run_refused_after_an_asset_changes(mi, scene_dir, tmp_path):
    from rrf.model import checkpoint
    from rrf.realtime.runs import load_run, model_dir_for
    from tests.rrf.model.test_ensemble import _random_model

    work = tmp_path / "scenes"
    shutil.copytree(scene_dir, work)
    xml = str(work / "mesh_obj.xml")
    sc = load_scene("xml", xml, **BOXES)
    run = tmp_path / "run"
    checkpoint.save_checkpoint(run / "model.npz", _random_model(), scene_name=sc.name, scene_fingerprint=sc.fingerprint,
                               extra={"scene_config": dict(name="xml", path=xml, **BOXES)})
    assert load_run(run)[0].fingerprint == sc.fingerprint
    key = dict(scene={"name": "xml"}, data={}, model={}, partition={}, train={}, seed=0)
    obj = work / "meshes" / "box.obj"
    obj.write_text(obj.read_text().replace("v 0.5 0.5 0.5", "v 0.5 0.7 0.5"))
    with pytest.raises(ValueError, match="trained on another version of scene mesh_obj") as e:
        load_run(run)
    _one_line(e)
    after = load_scene("xml", xml, **BOXES)
    assert model_dir_for(key, after.fingerprint) != model_dir_for(key, sc.fingerprint)  # the cache retrains
