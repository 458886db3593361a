"""The generated built-in scenes (rrf.scene.generated): deterministic files in the scene cache, their
counts, object ids, closed rooms, direct light, boxes and fingerprints."""
from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from rrf.scene.library import COMPLEX_SCENES

SUPPORT = {"plant": ("table", "book"), "kitchen": ("counter", "toaster")}  # movable object and what it stands on


def _world_triangles(sc, k: int) -> np.ndarray:
    """(M, 3, 3) world triangles of object k, read back from Mitsuba (instances: their transform)."""
    o = sc._objects[k]
    v = np.array(o.shape.vertex_positions_buffer(), np.float64).reshape(-1, 3)
    f = np.array(o.shape.faces_buffer(), np.int64).reshape(-1, 3)
    if o.instance is not None:
        T = sc._rest[o.handle][1]
        v = v @ T[:3, :3].T + T[:3, 3]
    return v[f]


def _all_triangles(sc) -> np.ndarray:
    return np.concatenate([_world_triangles(sc, k) for k in range(len(sc.object_ids))])


@pytest.mark.parametrize("name", COMPLEX_SCENES)
def test_generation_is_deterministic_and_cached(mi, tmp_path, name):
    from rrf.scene.generated import generated_folder

    t = time.perf_counter()
    _, a, info = generated_folder(name, root=tmp_path / "a")
    seconds = time.perf_counter() - t
    _, b, _ = generated_folder(name, root=tmp_path / "b")
    files = sorted(p.name for p in a.iterdir())
    assert files == sorted(p.name for p in b.iterdir()) and "scene.json" in files
    assert not [f for f in files if f.startswith(".")]  # no temporary file left behind
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    assert a.name == f"{name}-{info['hash']}" and seconds < 20.0
    stamp = {p.name: p.stat().st_mtime_ns for p in a.iterdir()}
    generated_folder(name, root=tmp_path / "a")  # a folder with a manifest is reused
    assert stamp == {p.name: p.stat().st_mtime_ns for p in a.iterdir()}
    lost = sorted(info["meshes"])[0]
    (a / lost).unlink()
    generated_folder(name, root=tmp_path / "a")  # a folder that lost a file is written again
    assert (a / lost).read_bytes() == (b / lost).read_bytes()


def test_plant_has_hundreds_of_leaves(scenes):
    """Leaves counted as connected components of the leaf meshes Mitsuba loaded."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    sc = scenes("plant")
    leaves, tris = 0, 0
    for k, oid in enumerate(sc.object_ids):
        if not oid.startswith("leaves-"):
            continue
        f = np.array(sc._objects[k].shape.faces_buffer(), np.int64).reshape(-1, 3)
        n = int(f.max()) + 1
        edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]]])
        graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
        leaves += connected_components(graph, directed=False)[0]
        tris += len(f)
    assert leaves >= 500
    extent = np.ptp(_world_triangles(sc, sc.object_index("leaves-0")), axis=1).max(-1)
    assert np.median(extent) < 0.05  # leaf triangles small against the 2-unit room
    assert sc.one_sided[[sc.object_index(f"leaves-{s}") for s in range(3)]].sum() == 0  # two-sided


def test_kitchen_counts_instances_materials(scenes):
    sc = scenes("kitchen")
    assert len(sc.object_ids) >= 150 and len(set(sc.object_ids)) == len(sc.object_ids)
    shapes = {id(o.shape): o.shape for o in sc._objects}
    assert sum(s.face_count() for s in shapes.values()) >= 100_000  # stored triangles (instanced once)
    inst = [o for o in sc._objects if o.instance is not None]
    assert sorted(o.object_id for o in inst) == sorted(f"chair-{k}/{s}" for k in range(4) for s in ("frame", "seat"))
    assert {o.handle for o in inst} == {f"chair-{k}" for k in range(4)}
    copies = [o for o in sc._objects if o.object_id.startswith("jar-")]
    assert len(copies) == 48 and len({id(o.shape) for o in copies}) == 48  # copies of a group: meshes of their own
    assert sc.glossy.sum() >= 100 and (~sc.has_diffuse).sum() >= 30  # rough plastics and rough conductors
    bsdfs = " ".join(str(o.shape.bsdf()) for o in sc._objects)
    assert "BitmapTexture" in bsdfs and "Checkerboard" in bsdfs


@pytest.mark.parametrize("name", COMPLEX_SCENES)
def test_every_object_maps_from_its_hits(scenes, name):
    """Rays aimed at an object's triangles (its largest and some at random) from just in front hit
    that object's id for at least one of them; every hit of the default view maps to an object."""
    from rrf.scene.camera import make_camera
    from rrf.scene.gbuffer import render_gbuffer, surface_attributes

    sc = scenes(name)
    rng = np.random.default_rng(1)
    origins, dirs, want = [], [], []
    for k in range(len(sc.object_ids)):
        tri = _world_triangles(sc, k)
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area = np.linalg.norm(n, axis=1)
        pick = np.r_[np.argsort(-area)[:8], rng.choice(len(tri), min(len(tri), 24), replace=False)]
        c = tri[pick].mean(1)
        nn = n[pick] / area[pick, None]
        origins.append(c + 1e-3 * nn)
        dirs.append(-nn)
        want += [k] * len(pick)
    valid, *_, oid, _ = surface_attributes(sc, np.concatenate(origins), np.concatenate(dirs))
    want = np.array(want)
    found = np.zeros(len(sc.object_ids), bool)
    found[want[valid & (oid == want)]] = True
    assert found.all(), [sc.object_ids[k] for k in np.flatnonzero(~found)]
    d = sc.defaults
    g, _ = render_gbuffer(sc, make_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov, 96, 72), with_direct=False)
    assert g.hit.mean() > 0.9 and len(np.unique(g.object_id[g.hit])) >= (15 if name == "plant" else 80)


@pytest.mark.parametrize("name", COMPLEX_SCENES)
def test_room_is_closed(mi, scenes, name):
    from rrf.scene.library import BUILDERS
    from rrf.scene.leaks import count_leaks, random_cameras, seam_cameras

    sc = scenes(name)
    cams = seam_cameras(sc, 20, 33, seed=5)
    aimed = count_leaks(sc, cams)
    assert aimed["leaks"] == 0 and aimed["inside_pixels"] > 0.5 * 20 * 33 * 33, aimed["per_camera"]
    if name == "plant":  # the check has power: the open-seamed walls leak (the same walls in both rooms)
        bare = mi.load_dict(BUILDERS[name](mi, closed=False)[0], optimize=False)
        assert count_leaks(bare, cams)["leaks"] > 0
    assert count_leaks(sc, random_cameras(sc, 4, 64, 48, seed=6))["leaks"] == 0
    tris = _all_triangles(sc)
    assert (tris >= -1.0 - 1e-6).all() and (tris <= 1.0 + 1e-6).all()  # nothing outside the room


@pytest.mark.parametrize("name", COMPLEX_SCENES)
def test_direct_light_equals_path_tracer_direct_part(scenes, tiny_camera, name):
    from rrf.scene.camera import primary_rays
    from rrf.scene.gbuffer import render_gbuffer
    from rrf.scene.reference import trace_paths

    sc = scenes(name)
    d = sc.defaults
    cam = tiny_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov, 32, 24)
    _, direct = render_gbuffer(sc, cam)
    o, dirs = primary_rays(cam)
    pt = trace_paths(sc, o, dirs, spp=1, seed=1, max_depth=2).reshape(direct.shape)  # point light: noise-free
    close = np.isclose(direct, pt, rtol=1e-4, atol=1e-6).all(-1)
    assert (~close).sum() <= max(2, int(0.01 * close.size)), f"{(~close).sum()} of {close.size} pixels differ"
    assert direct.max() > 0.1


@pytest.mark.parametrize("name", COMPLEX_SCENES)
def test_boxes_and_light_clearance(scenes, name):
    """Every point of the light box is >= 0.2 from every triangle (bounded below by the distance
    to each triangle's bounding box), and rays from points of the light box travel >= 0.2."""
    from rrf.scene.gbuffer import surface_attributes

    sc = scenes(name)
    lb = sc.light_box
    for box in (sc.light_box, sc.camera_box, sc.target_box):
        assert box.shape == (2, 3) and (box[1] > box[0]).all()
    assert (lb[0] <= sc.defaults.light).all() and (np.asarray(sc.defaults.light) <= lb[1]).all()
    tris = _all_triangles(sc)
    lo, hi = tris.min(1), tris.max(1)
    gap = np.maximum(0.0, np.maximum(lo - lb[1], lb[0] - hi))
    assert np.linalg.norm(gap, axis=1).min() >= 0.2
    rng = np.random.default_rng(0)
    corners = np.array([[lb[i, 0], lb[j, 1], lb[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    pts = np.repeat(np.concatenate([corners, rng.uniform(lb[0], lb[1], (24, 3))]), 256, axis=0)
    dirs = rng.normal(size=pts.shape)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    valid, _, _, t, *_ = surface_attributes(sc, pts, dirs)
    assert (t[valid] >= 0.2).all() and valid.mean() > 0.8  # the room's open side lets some rays out
    assert (sc.camera_box[0, 2] > 1.0) and sc.target_box[1, 2] < 1.0  # cameras at the open side look in


@pytest.mark.parametrize("name", COMPLEX_SCENES)
def test_movable_object_stays_on_its_support(scenes, name):
    """The declared range keeps the movable object's footprint (rotated about its rest centre, then
    offset) on the top of what it stands on."""
    sc = scenes(name)
    support, obj = SUPPORT[name]
    assert sc.defaults.movable == (obj,)
    rng_ = sc.defaults.movable_ranges[obj]
    rest = _world_triangles(sc, sc.object_index(obj)).reshape(-1, 3)
    top = _world_triangles(sc, sc.object_index(support)).reshape(-1, 3)
    assert abs(rest[:, 1].min() - top[:, 1].max()) < 1e-6  # it rests on the support
    centre = (rest.min(0) + rest.max(0)) / 2
    for a in np.radians(np.linspace(*rng_["angle"], 5)):
        R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
        for off in np.array(rng_["translation"]):
            p = (rest - centre) @ R.T + centre + off
            assert (p[:, [0, 2]] >= top[:, [0, 2]].min(0)).all() and (p[:, [0, 2]] <= top[:, [0, 2]].max(0)).all()


def test_fingerprint_follows_the_generator(mi, monkeypatch, tmp_path, scenes):
    import rrf.scene.library as library
    from rrf.scene.generated import generated_folder
    from rrf.scene.generated.plant import PlantParams
    from rrf.scene.load import load_scene

    sc = scenes("plant")
    _, folder, info = generated_folder("plant")
    assert sc.fingerprint == f"builtin:plant:{info['hash']}" and scenes("kitchen").fingerprint.startswith("builtin:kitchen:")
    fewer = dataclasses.replace(PlantParams(), leaves=520)
    d, defaults = library.plant(mi, params=fewer, root=tmp_path)
    assert defaults.version != info["hash"] and (tmp_path / f"plant-{defaults.version}" / "scene.json").is_file()
    monkeypatch.setitem(library.BUILDERS, "plant", lambda m: library.plant(m, params=fewer, root=tmp_path))
    assert load_scene("plant").fingerprint == f"builtin:plant:{defaults.version}"
    assert dataclasses.replace(PlantParams(), seed=36) != PlantParams()


@pytest.mark.parametrize("name", COMPLEX_SCENES)
def test_meshes_are_finite_without_degenerate_triangles(scenes, name):
    sc = scenes(name)
    tris = _all_triangles(sc)
    area = np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
    assert np.isfinite(tris).all() and area.min() > 0


@pytest.mark.slow
def test_plant_trains_and_renders_from_the_command_line(tmp_path):
    """train_rrf scene=plant preset=debug (with the book declared movable) from an empty scene cache,
    then render_rrf of its run with the book moved: both exit 0, the frame is finite and lit."""
    import os
    import subprocess
    import sys

    from frames.exr import read_frame
    from tests.paths import REPO

    env = {**os.environ, "RRF_SCENE_CACHE": str(tmp_path / "scenes"), "PYTHONPATH": str(REPO)}
    run = tmp_path / "run"
    train = [sys.executable, "-m", "experiments.train_rrf", "preset=debug", "scene=plant", "scene.movable_builtin=true",
             "progress=false", f"data.cache_dir={tmp_path / 'data'}", f"hydra.run.dir={run}"]
    proc = subprocess.run(train, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert any(p.name.startswith("plant-") for p in (tmp_path / "scenes").iterdir())
    render = [sys.executable, "-m", "experiments.render_rrf", "preset=debug", f"run_dir={run}", "light=[0.1,0.6,0]",
              "pose=[{object:book,translation:[0,0,0.05],angle:20}]", f"out={tmp_path / 'f.exr'}", "progress=false"]
    proc = subprocess.run(render, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    frame = read_frame(str(tmp_path / "f.exr"))
    rgb = np.stack([frame[c] for c in ("R", "G", "B")], -1)
    assert np.isfinite(rgb).all() and rgb.mean() > 0.01
