"""Big XML scenes (bench.scene_load's synthetic rooms): loading scales, object ids, per-object
attributes and the fingerprint hold at thousands of shapes, every G-buffer hit maps to its object;
meshes with non-finite vertices or undefined shading normals are refused, zero-area triangles warned."""
from __future__ import annotations

import time

import numpy as np
import pytest

from bench.scene_load import BSDF_IDS, box_mesh, expected_object_count, write_ply, write_synthetic_scene
from rrf.scene.camera import make_camera
from rrf.scene.gbuffer import trace_gbuffer
from rrf.scene.load import SceneError, load_scene, xml_fingerprint
from rrf.scene.validation import mesh_defects

# Attributes of the synthetic scenes' four BSDFs, from their XML values (not from rrf.scene.materials):
# (roughness alpha, glossy, has a diffuse albedo)
EXPECTED = {"matte": (1.0, False, True), "plastic": (0.2, True, True), "metal": (0.15, True, False),
            "paint": (0.4 ** 2, True, True)}
GROUP_BSDF = {"group-0": "paint", "group-1": "metal"}


def _bsdf_of(object_id: str) -> str:
    """The BSDF id the generator gave an object (walls: matte, side walls: plastic)."""
    if object_id in ("floor", "ceiling", "back", "front"):
        return "matte"
    if object_id in ("left", "right"):
        return "plastic"
    i = int(object_id.split("/")[0].rsplit("-", 1)[1])
    if object_id.startswith("inst-"):  # group-1: a PLY box in metal
        group = f"group-{(i // 4) % 3}"
        if group == "group-2":
            return "matte" if object_id.endswith("/g2-base") else "plastic"
        return GROUP_BSDF[group]
    return BSDF_IDS[(i // 4) % 4]


def _gbuffer(scene, size):
    d = scene.defaults
    return trace_gbuffer(scene, make_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov, size, size)).gbuffer


def _check_mapping(scene, g):
    """Every hit pixel maps to an object whose world bounding box holds the hit point."""
    oid = np.asarray(g.object_id)
    hits = oid >= 0
    assert hits.sum() > 0.9 * oid.size
    pos = np.asarray(g.position)[hits]
    boxes = np.array([[np.array(o.outer.bbox().min).ravel(), np.array(o.outer.bbox().max).ravel()] for o in scene._objects])
    lo, hi = boxes[oid[hits], 0], boxes[oid[hits], 1]
    eps = 1e-4
    assert ((pos >= lo - eps) & (pos <= hi + eps)).all()
    assert np.isfinite(np.asarray(g.normal)[hits]).all()
    return len(np.unique(oid[hits]))


@pytest.fixture(scope="module")
def big_1000(tmp_path_factory):
    path = write_synthetic_scene(tmp_path_factory.mktemp("big"), 1000)
    return path, load_scene("xml", path)


def test_a_thousand_shapes_get_their_ids_and_attributes(big_1000):
    _, scene = big_1000
    assert len(scene.object_ids) == len(set(scene.object_ids)) == expected_object_count(1000)
    assert sum(i.startswith("mesh-") for i in scene.object_ids) == 250
    assert sum(i.startswith("inst-") and "/" in i for i in scene.object_ids) == 2 * sum(
        1 for i in range(1000) if i % 4 == 3 and (i // 4) % 3 == 2)
    for k, oid in enumerate(scene.object_ids):
        rough, glossy, diffuse = EXPECTED[_bsdf_of(oid)]
        assert scene.roughness[k] == pytest.approx(rough, rel=1e-6), oid
        assert (bool(scene.glossy[k]), bool(scene.has_diffuse[k])) == (glossy, diffuse), oid
    # objects sharing a BSDF hold equal but separate attribute rows
    assert scene._objects[6].specular is not scene._objects[7].specular


def test_a_thousand_shapes_map_every_hit_to_its_object(big_1000):
    _, scene = big_1000
    assert _check_mapping(scene, _gbuffer(scene, 64)) > 100


def test_the_fingerprint_follows_every_mesh_and_not_the_folder(big_1000, tmp_path):
    path, scene = big_1000
    copy = write_synthetic_scene(tmp_path, 1000)
    assert xml_fingerprint(copy) == scene.fingerprint
    pos, nrm, tri = box_mesh()
    write_ply(tmp_path / "meshes_1000" / "box_996.ply", pos * 0.01, tri, nrm)
    assert xml_fingerprint(copy) != scene.fingerprint


def _median_load(path, repeats=3):
    load_scene("xml", path)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        load_scene("xml", path)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def test_loading_grows_about_linearly_in_shapes(tmp_path):
    """Eight times the shapes: at most 12x the time (a per-shape pass over all parameters made it
    about 40x)."""
    small, large = write_synthetic_scene(tmp_path, 300), write_synthetic_scene(tmp_path, 2400)
    assert _median_load(large) < 12 * _median_load(small)


def test_load_scene_reports_its_stages(big_1000):
    path, _ = big_1000
    stages = {}
    t0 = time.perf_counter()
    load_scene("xml", path, stages=stages)
    total = time.perf_counter() - t0
    assert set(stages) == {"mitsuba_load", "fingerprint", "object_table", "attributes", "meshes", "parameters"}
    assert all(v >= 0 for v in stages.values()) and sum(stages.values()) <= total * 1.01


@pytest.mark.slow
def test_ten_thousand_shapes_load_in_seconds_and_map_every_hit(tmp_path):
    path = write_synthetic_scene(tmp_path, 10000)
    load_scene("xml", path)
    t0 = time.perf_counter()
    scene = load_scene("xml", path)
    assert time.perf_counter() - t0 < 10.0
    assert len(scene.object_ids) == expected_object_count(10000)
    assert _check_mapping(scene, _gbuffer(scene, 64)) > 300


# --- bad meshes -------------------------------------------------------------------------------------

QUAD = np.array([[-0.5, -1.0, -0.5], [0.5, -1.0, -0.5], [0.5, -1.0, 0.5], [-0.5, -1.0, 0.5], [0.8, -1.0, 0.8]], np.float32)
QUAD_TRIS = np.array([[0, 2, 1], [0, 3, 2]])
UP = np.tile([0.0, 1.0, 0.0], (5, 1))


def _scene_with(folder, shape_xml: str) -> str:
    """A small closed-enough scene: a back wall, a point light and ``shape_xml``; its boxes sidecar."""
    import json

    xml = ('<scene version="3.0.0">\n<shape type="rectangle" id="wall"><transform name="to_world">'
           '<translate z="-1"/></transform></shape>\n' + shape_xml +
           '\n<emitter type="point"><point name="position" x="0" y="0.6" z="0"/></emitter>\n</scene>\n')
    path = folder / "bad.xml"
    path.write_text(xml)
    (folder / "bad.boxes.json").write_text(json.dumps({"light_box": [[0, 0.5, 0], [0, 0.6, 0]],
                                                       "camera_box": [[0, 0, 3], [0, 0, 3]],
                                                       "target_box": [[0, -1, 0], [0, -1, 0]]}))
    return str(path)


def _ply_shape(folder, name, positions, tris, normals=None, sid="floor-mesh"):
    write_ply(folder / name, positions, tris, normals)
    return f'<shape type="ply" id="{sid}"><string name="filename" value="{name}"/></shape>'


def test_a_ply_with_nan_vertices_is_refused_naming_the_shape_and_the_count(tmp_path):
    pos = QUAD.copy()
    pos[[1, 3]] = np.nan
    path = _scene_with(tmp_path, _ply_shape(tmp_path, "nan.ply", pos, QUAD_TRIS))
    with pytest.raises(SceneError, match=r"shape 'floor-mesh' \(nan.ply\) has 2 of 5 vertices with a non-finite position"):
        load_scene("xml", path)


def test_an_obj_with_an_inf_vertex_inside_a_shapegroup_is_refused(tmp_path):
    (tmp_path / "inf.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 inf 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n")
    xml = ('<shape type="shapegroup" id="grp"><shape type="obj" id="leaf"><string name="filename" value="inf.obj"/>'
           '</shape></shape><shape type="instance" id="plant"><ref id="grp"/></shape>')
    with pytest.raises(SceneError, match=r"shape 'leaf' \(inf.obj\) has 1 of 4 vertices with a non-finite position"):
        load_scene("xml", _scene_with(tmp_path, xml))


@pytest.mark.parametrize("bad", [np.nan, 0.0])
def test_a_ply_whose_normals_would_make_the_gbuffer_normal_undefined_is_refused(tmp_path, bad):
    nrm = UP.copy()
    nrm[2] = bad  # NaN, or a zero normal that Mitsuba's normalisation turns into NaN
    path = _scene_with(tmp_path, _ply_shape(tmp_path, "n.ply", QUAD, QUAD_TRIS, nrm))
    with pytest.raises(SceneError, match=r"shape 'floor-mesh' has 1 of 5 vertex normals that are not finite"):
        load_scene("xml", path)


def test_zero_area_triangles_are_tolerated_with_one_warning(tmp_path, capsys):
    tris = np.concatenate([QUAD_TRIS, [[0, 1, 1], [0, 1, 4 - 4], [1, 2, 2]]])  # repeated indices
    nrm = UP.copy()
    nrm[4] = np.nan  # only on a vertex no triangle rays can hit uses: harmless
    pos = QUAD.copy()
    tris = np.concatenate([tris, [[0, 2, 4]]])  # collinear corners (0, 2 and 4 on the diagonal)
    pos[4] = [0.8, -1.0, 0.8]
    path = _scene_with(tmp_path, _ply_shape(tmp_path, "zero.ply", pos, tris, nrm))
    scene = load_scene("xml", path)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warning: ") and "'floor-mesh' 4 of 6" in err[0], err
    load_scene("xml", path)
    assert capsys.readouterr().err == ""  # once per scene and process
    g = _gbuffer(scene, 16)
    hit = np.asarray(g.object_id) == scene.object_ids.index("floor-mesh")
    assert hit.any() and np.isfinite(np.asarray(g.normal)[hit]).all()


def test_mesh_defects_counts_against_a_direct_count():
    rng = np.random.default_rng(3)
    pos = rng.normal(size=(40, 3))
    tris = rng.integers(0, 40, size=(60, 3))
    tris[:7, 1] = tris[:7, 0]  # repeated index: zero area
    pos[39] = pos[38] * 2 - pos[37]  # collinear with 37 and 38
    tris[7] = [37, 38, 39]
    nrm = rng.normal(size=(40, 3))
    nrm[5] = np.inf
    d = mesh_defects(pos, tris, nrm)
    area = 0.5 * np.linalg.norm(np.cross(pos[tris[:, 1]] - pos[tris[:, 0]], pos[tris[:, 2]] - pos[tris[:, 0]]), axis=1)
    assert d.zero_area == int((area == 0).sum()) >= 8
    assert d.bad_normals == int(5 in tris[area > 0])
    pos[[2, 9]] = np.nan
    assert mesh_defects(pos, tris).bad_positions == 2 and mesh_defects(pos, tris).vertices == 40


def test_a_command_on_a_scene_with_a_bad_mesh_stops_with_one_line_and_no_output(tmp_path):
    import os
    import subprocess
    import sys

    from tests.paths import REPO

    pos = QUAD.copy()
    pos[0] = np.nan
    path = _scene_with(tmp_path, _ply_shape(tmp_path, "nan.ply", pos, QUAD_TRIS))
    out = tmp_path / "ref.exr"
    p = subprocess.run([sys.executable, "-m", "experiments.reference", "scene=xml", f"scene.path={path}", f"out={out}",
                        "preset=debug"], cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)}, capture_output=True,
                       text=True, timeout=180)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1, p.stderr
    assert lines[0].startswith("error: ") and "shape 'floor-mesh' (nan.ply) has 1 of 5 vertices" in lines[0]
    assert not out.exists() and not (tmp_path / "ref.exr.json").exists()


def test_evaluated_shape_calls_give_the_symbolic_calls_g_buffer_and_direct_light(tmp_path, monkeypatch):
    """A scene above ``EVALUATED_CALLS_ABOVE`` objects traces with evaluated calls over its shapes:
    the same G-buffer and direct light as symbolic calls."""
    from rrf.scene import backend, gbuffer

    if not backend.is_vectorized():
        pytest.skip("calls over shapes are a vectorised variant's")
    scene = load_scene("xml", write_synthetic_scene(tmp_path, 40))
    out = {}
    for limit in (10_000, 10):  # symbolic, then evaluated
        monkeypatch.setattr(gbuffer, "EVALUATED_CALLS_ABOVE", limit)
        view = _gbuffer_view(scene, 24)
        out[limit] = (view.gbuffer, gbuffer.direct_light(scene, view))
    (g0, d0), (g1, d1) = out[10_000], out[10]
    for a, b in zip(g0, g1):
        np.testing.assert_allclose(np.asarray(a, np.float64), np.asarray(b, np.float64), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(d0, d1, rtol=1e-5, atol=1e-7)
    assert np.array_equal(g0.object_id, g1.object_id) and (g0.object_id >= 0).mean() > 0.9


def _gbuffer_view(scene, size):
    d = scene.defaults
    return trace_gbuffer(scene, make_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov, size, size))
