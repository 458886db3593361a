"""Scene loading (rrf.scene.load, rrf.scene.library): built-in and XML scenes, moves, and errors."""
from __future__ import annotations

import numpy as np
import pytest

from rrf.scene.camera import primary_rays
from rrf.scene.gbuffer import render_gbuffer
from rrf.scene.reference import trace_paths
from rrf.scene.load import SceneError, load_scene, validate_box
from rrf.scene.library import BUILTIN_SCENES

XML_BOXES = dict(
    light_box=[[-1.0, 1.5, 0.0], [1.0, 2.5, 2.0]],
    camera_box=[[-0.5, 0.8, 2.5], [0.5, 1.2, 3.5]],
    target_box=[[-0.5, 0.0, -0.5], [0.5, 0.5, 0.5]],
)
CORNELL_IDS = ["floor", "ceiling", "back", "green-wall", "red-wall", "small-box", "large-box"]


def _render_tiny(sc, tiny_camera):
    d = sc.defaults
    cam = tiny_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov)
    g, direct = render_gbuffer(sc, cam)
    o, dirs = primary_rays(cam)
    full = trace_paths(sc, o, dirs, spp=2, seed=0, max_depth=-1)
    return g, direct, full


@pytest.mark.parametrize("name", BUILTIN_SCENES)
def test_builtin_scene_loads_and_renders(scenes, tiny_camera, name):
    sc = scenes(name)
    g, direct, full = _render_tiny(sc, tiny_camera)
    assert g.hit.mean() > 0.8
    assert len(np.unique(g.object_id[g.hit])) >= 4
    assert np.isfinite(direct).all() and (direct >= 0).all() and direct.max() > 0.05
    assert np.isfinite(full).all() and (full >= 0).all() and full.mean() > direct.mean() * 0.9
    assert len(sc.object_ids) == len(set(sc.object_ids)) == len(list(sc.mi_scene.shapes()))
    for box in (sc.light_box, sc.camera_box, sc.target_box):
        assert box.shape == (2, 3) and (box[1] >= box[0]).all()
    assert (sc.light_box[0] <= sc.defaults.light).all() and (np.asarray(sc.defaults.light) <= sc.light_box[1]).all()
    np.testing.assert_allclose(sc.light_position, sc.defaults.light, rtol=1e-6)
    np.testing.assert_allclose(sc.light_intensity, sc.defaults.light_intensity, rtol=1e-6)
    for m in sc.defaults.movable:
        sc.object_index(m)
    # every light position in the light box keeps its 0.2 distance from all surfaces (module docs)
    bb = sc.bbox
    assert (sc.light_box[0] >= bb[0] + 0.2 - 1e-9).all() and (sc.light_box[1] <= bb[1] - 0.2 + 1e-9).all()


def test_cornell_keeps_per_object_ids(scenes):
    """optimize=False: the white walls sharing one BSDF are not merged."""
    sc = scenes("cornell_box")
    assert sc.object_ids == CORNELL_IDS
    assert sc.fingerprint == "builtin:cornell_box:v3"
    assert len(set(sc.registry_ids.tolist())) == len(CORNELL_IDS)


def test_xml_scene_loads_and_renders(mi, data_dir, tiny_camera):
    sc = load_scene("xml", str(data_dir / "two_boxes.xml"), **XML_BOXES)
    assert sc.name == "two_boxes"
    assert sc.object_ids == ["floor", "diffuse-cube", "plastic-cube"]
    assert sc.glossy.tolist() == [False, False, True]
    np.testing.assert_allclose(sc.roughness, [1.0, 1.0, 0.2], rtol=1e-6)
    np.testing.assert_allclose(sc.light_position, [0, 2, 1])
    np.testing.assert_allclose(sc.light_intensity, [4, 4, 4])
    np.testing.assert_allclose(sc.defaults.light, np.mean(XML_BOXES["light_box"], 0))
    np.testing.assert_allclose(sc.defaults.camera_origin, np.mean(XML_BOXES["camera_box"], 0))
    np.testing.assert_allclose(sc.target_box, XML_BOXES["target_box"])
    assert sc.fingerprint.startswith("xml:")
    g, direct, full = _render_tiny(sc, tiny_camera)
    assert set(np.unique(g.object_id).tolist()) == {-1, 0, 1, 2}
    np.testing.assert_allclose(g.diffuse[g.object_id == 1], 0.0 * g.diffuse[g.object_id == 1] + [0.7, 0.2, 0.2], rtol=1e-6)
    assert direct.max() > 0.05 and np.isfinite(full).all()


def test_set_light_and_set_pose(mi, data_dir, tiny_camera):
    sc = load_scene("xml", str(data_dir / "two_boxes.xml"), **XML_BOXES)
    cam = tiny_camera((0.0, 1.0, 3.0), (0.0, 0.3, 0.0), fov=50.0)
    g0, d0 = render_gbuffer(sc, cam)
    sc.set_light([0.5, 1.5, 0.5], intensity=[8.0, 8.0, 8.0])
    np.testing.assert_allclose(sc.light_position, [0.5, 1.5, 0.5])
    _, d1 = render_gbuffer(sc, cam)
    assert np.abs(d1 - d0).max() > 0.01
    # Intensity scales direct light linearly at a fixed position.
    sc.set_light([0.5, 1.5, 0.5], intensity=[4.0, 4.0, 4.0])
    _, d2 = render_gbuffer(sc, cam)
    np.testing.assert_allclose(d1, 2 * d2, rtol=1e-5, atol=1e-7)
    # A mesh (cube) and a to_world shape (rectangle) move rigidly.
    M = np.eye(4)
    M[:3, 3] = [0.0, 0.0, 0.3]
    k = sc.object_index("plastic-cube")
    cube = next(s for s in sc.mi_scene.shapes() if s.id() == "plastic-cube")
    bb0 = np.array([np.array(cube.bbox().min).ravel(), np.array(cube.bbox().max).ravel()])
    sc.set_pose("plastic-cube", M)
    g1, _ = render_gbuffer(sc, cam)
    assert (g1.object_id != g0.object_id).any()
    np.testing.assert_array_equal(sc.poses[k], M)
    bb1 = np.array([np.array(cube.bbox().min).ravel(), np.array(cube.bbox().max).ravel()])
    np.testing.assert_allclose(bb1 - bb0, [[0, 0, 0.3], [0, 0, 0.3]], atol=1e-5)  # moved by 0.3 along z
    F = np.eye(4)
    F[:3, 3] = [0.0, -0.25, 0.0]
    sc.set_pose("floor", F)
    g2, _ = render_gbuffer(sc, cam)
    floor = g2.object_id == sc.object_index("floor")
    np.testing.assert_allclose(g2.position[floor][:, 1], -0.25, atol=1e-5)
    sc.reset_poses()
    g3, _ = render_gbuffer(sc, cam)
    np.testing.assert_array_equal(g3.object_id, g0.object_id)
    np.testing.assert_allclose(g3.position, g0.position, atol=1e-5)
    with pytest.raises(SceneError, match="no object 'teapot'"):
        sc.set_pose("teapot", M)
    with pytest.raises(SceneError, match="finite"):
        sc.set_light([np.nan, 0, 0])


def test_unnamed_xml_shapes_can_move(mi, data_dir, tmp_path, tiny_camera):
    """Shapes without an id get a made-up parameter name in Mitsuba; they must still move."""
    text = (data_dir / "two_boxes.xml").read_text().replace(' id="floor"', "").replace(' id="light"', "")
    path = tmp_path / "unnamed.xml"
    path.write_text(text)
    sc = load_scene("xml", str(path), **XML_BOXES)
    assert sc.object_ids[0] == "shape_0"
    F = np.eye(4)
    F[:3, 3] = [0.0, -0.25, 0.0]
    sc.set_pose("shape_0", F)
    sc.set_light([0.2, 1.8, 0.5])
    g, _ = render_gbuffer(sc, tiny_camera((0.0, 1.0, 3.0), (0.0, 0.3, 0.0), fov=50.0))
    np.testing.assert_allclose(g.position[g.object_id == 0][:, 1], -0.25, atol=1e-5)


def _one_line(exc) -> str:
    msg = str(exc.value)
    assert msg and "\n" not in msg
    return msg


@pytest.mark.parametrize(
    "fixture, words",
    [
        ("does_not_exist.xml", "no such file"),
        ("malformed.xml", "not a loadable Mitsuba scene"),
        ("no_emitter.xml", "no point emitter"),
        ("two_point_lights.xml", "point light 'light-a' at [0.0, 1.0, 0.0] lies outside scene.light_box"),
    ],
)
def test_xml_scene_errors(mi, data_dir, fixture, words):
    path = str(data_dir / fixture)
    with pytest.raises(SceneError) as e:
        load_scene("xml", path, **XML_BOXES)
    msg = _one_line(e)
    assert words in msg and fixture in msg


@pytest.mark.parametrize(
    "box, words",
    [
        ([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]], "inverted along x"),
        ([[0.0, 1.0, 1.0], [1.0, 0.0, 0.0]], "inverted along y,z"),
        ([[0.0, 0.0, 0.0]], r"got shape \(1, 3\)"),
        ([0.0, 0.0, 0.0, 1.0, 1.0, 1.0], r"got shape \(6,\)"),
        ([[0, 0], [1, 1]], r"got shape \(2, 2\)"),
        (3.0, "got shape scalar"),
        ("abc", "must be"),
        ([[0.0, 0.0, 0.0], [1.0, np.inf, 1.0]], "non-finite"),
    ],
)
def test_bad_boxes(mi, data_dir, box, words):
    with pytest.raises(SceneError, match=words) as e:
        load_scene("cornell_box", light_box=box)
    assert "scene.light_box" in _one_line(e)
    with pytest.raises(SceneError, match=words) as e:
        load_scene("xml", str(data_dir / "two_boxes.xml"), **dict(XML_BOXES, camera_box=box))
    assert "scene.camera_box" in _one_line(e)


def test_flat_box_is_allowed():
    np.testing.assert_array_equal(validate_box("b", [[0, 1, 2], [0, 3, 2]]), [[0, 1, 2], [0, 3, 2]])


def test_scene_name_and_argument_errors(mi, data_dir):
    with pytest.raises(SceneError) as e:
        load_scene("sponza")
    msg = _one_line(e)
    assert "unknown scene 'sponza'" in msg and all(n in msg for n in BUILTIN_SCENES)
    with pytest.raises(SceneError, match="needs scene.path"):
        load_scene("xml")
    with pytest.raises(SceneError, match="needs scene.target_box"):
        load_scene("xml", str(data_dir / "two_boxes.xml"), XML_BOXES["light_box"], XML_BOXES["camera_box"], None)
    assert issubclass(SceneError, ValueError)


def test_xml_boxes_from_the_sidecar(mi, data_dir, tmp_path):
    """An XML scene takes the boxes not given from FILE.boxes.json beside it (the given ones win);
    a sidecar that lacks a box or holds a bad one is a one-line error naming it; the config layer
    writes what it took into the scene section (records and the model cache's key)."""
    import json
    import shutil

    from omegaconf import OmegaConf

    from rrf.realtime.from_config import complete_scene_section
    from experiments.schema_sections import SceneConfig

    xml = tmp_path / "room.xml"
    shutil.copy(data_dir / "two_boxes.xml", xml)
    with pytest.raises(SceneError, match=r"needs scene.camera_box.*room.boxes.json") as e:  # no light box: fixed lights
        load_scene("xml", str(xml))
    _one_line(e)
    side = tmp_path / "room.boxes.json"
    side.write_text(json.dumps({**XML_BOXES, "fov_range": [30, 40]}))
    sc = load_scene("xml", str(xml))
    np.testing.assert_array_equal(sc.camera_box, XML_BOXES["camera_box"])
    own = [[-0.1, 0.2, 2.0], [0.1, 0.3, 2.5]]
    sc = load_scene("xml", str(xml), camera_box=own)
    np.testing.assert_array_equal(sc.camera_box, own)
    np.testing.assert_array_equal(sc.light_box, XML_BOXES["light_box"])
    scfg = OmegaConf.structured(SceneConfig(name="xml", path=str(xml), camera_box=own))
    complete_scene_section(scfg)
    assert scfg.camera_box == own and scfg.light_box == XML_BOXES["light_box"] and list(scfg.fov_range) == [30, 40]
    for text, words in (('{"light_box": [[0,0,0],[1,1,1]]}', "lacks camera_box, target_box"), ("[1,", "is not JSON"),
                        (json.dumps({**XML_BOXES, "target_box": [[0, 0, 0], [-1, 1, 1]]}), "target_box is inverted"),
                        (json.dumps({**XML_BOXES, "fov_range": "wide"}), "fov_range must be"),
                        (json.dumps({**XML_BOXES, "fov_range": [50, 40]}), "fov_range must satisfy")):
        side.write_text(text)
        with pytest.raises(SceneError, match=words) as e:
            load_scene("xml", str(xml))
        assert "room.boxes.json" in _one_line(e)


@pytest.mark.parametrize("name", BUILTIN_SCENES)
def test_builtin_fingerprints_and_objects_unchanged(scenes, name):
    """Built-in scenes keep their fingerprints (model caches and runs stay valid) and one object per
    shape, in shape order, none placed by an instance."""
    sc = scenes(name)
    assert sc.fingerprint == f"builtin:{name}:v3"
    assert sc.object_ids == [sh.id() for sh in sc.mi_scene.shapes()]
    assert (sc.instance_ids == 0).all() and [sc.handle_of(o) for o in sc.object_ids] == sc.object_ids
