"""The built-in rooms are closed from inside: no pixel-centre ray slips between two walls, and no
geometry lies outside the room.

The leak check aims cameras at seam points (odd image size: the centre ray goes exactly through the
seam, and the centre column lies along a vertical seam), which is where Mitsuba's open-seamed
rectangles leak; random cameras almost never put a pixel centre within float32 error of a seam
(0 leaks over 200 random 256x256 cameras even for the open seams, docs/scenes.md, "Closed rooms").
"""
from __future__ import annotations

import numpy as np
import pytest

from rrf.scene.library import BUILDERS, BUILTIN_SCENES, STRIP
from rrf.scene.leaks import ROOM_BOX, count_leaks, rays_inside_room, seam_cameras, seam_points

AIMED = 40  # cameras per scene, 33x33


@pytest.mark.parametrize("name", ["cornell_box", "textured_room"])
def test_open_seams_leak_closed_rooms_do_not(mi, scenes, name):
    sc = scenes(name)
    cams = seam_cameras(sc, AIMED, 33, seed=7)
    bare = mi.load_dict(BUILDERS[name](mi, closed=False)[0], optimize=False)
    before = count_leaks(bare, cams)
    assert before["leaks"] > 0  # the check has power: rays through the seams of plain rectangles miss both walls
    after = count_leaks(sc, cams)
    assert after["leaks"] == 0, after["per_camera"]
    assert after["inside_pixels"] == before["inside_pixels"] > 0.5 * AIMED * 33 * 33


@pytest.mark.parametrize("name", BUILTIN_SCENES)
def test_room_geometry_inside_and_objects_kept(mi, scenes, name):
    """No wall reaches outside [-1, 1]^3 (Mitsuba's tall Cornell box sinks 0.01 into the floor, as in
    mi.cornell_box()); the same object ids, in the same order, as the open-seamed scene; every wall
    faces into the room."""
    sc = scenes(name)
    bare = mi.load_dict(BUILDERS[name](mi, closed=False)[0], optimize=False)
    assert sc.object_ids == [s.id() for s in bare.shapes()]
    centre = np.zeros(3)
    walls = 0
    for s in sc.mi_scene.shapes():
        if s.id() in ("floor", "ceiling", "back", "green-wall", "red-wall", "left-wall", "right-wall"):
            assert s.is_mesh(), s.id()
            bb = s.bbox()
            lo, hi = (np.array(v, np.float64).ravel() for v in (bb.min, bb.max))
            assert (lo >= ROOM_BOX[0] - 1e-6).all() and (hi <= ROOM_BOX[1] + 1e-6).all(), (s.id(), lo, hi)
            p = np.array(s.vertex_position(0), np.float64).ravel()
            n = np.array(s.face_normal(0), np.float64).ravel()
            assert np.dot(centre - p, n) > 0, s.id()
            walls += 1
    assert walls == 5


def test_closed_walls_shade_like_rectangles(mi, scenes, tiny_camera):
    """Away from the seam strips (STRIP wide) the closed walls are the rectangles: same object,
    normal, albedo (checkerboard uv) and direct light at every pixel of a view of all five walls."""
    from rrf.scene.gbuffer import render_gbuffer
    from rrf.scene.library import textured_room
    from rrf.scene.load import load_scene

    import rrf.scene.library as library

    closed = scenes("textured_room")
    orig = library.BUILDERS["textured_room"]
    try:
        library.BUILDERS["textured_room"] = lambda m: textured_room(m, closed=False)
        bare = load_scene("textured_room")
    finally:
        library.BUILDERS["textured_room"] = orig
    cam = tiny_camera(origin=(0.1, 0.05, 3.3), target=(0.0, -0.1, 0.0), fov=45.0, width=48, height=40)
    (ga, da), (gb, db) = render_gbuffer(bare, cam), render_gbuffer(closed, cam)
    np.testing.assert_array_equal(ga.object_id, gb.object_id)
    np.testing.assert_allclose(gb.normal, ga.normal, atol=1e-5)
    np.testing.assert_allclose(gb.diffuse, ga.diffuse, atol=1e-5)
    np.testing.assert_allclose(db, da, rtol=1e-4, atol=1e-6)
    assert STRIP < 0.2 * 2 * np.tan(np.radians(45.0) / 2) * 2.3 / 1024  # a fifth of a pixel at 1024 px wide


def test_seam_points_and_inside_rays():
    rng = np.random.default_rng(0)
    p = seam_points(rng, 500)
    on_edges = (np.sum(np.isclose(np.abs(p), 1.0), axis=1) >= 2)
    assert on_edges.all() and (p[:, 2] < 1.0).all()  # never an edge of the open face z = +1
    o = np.array([[0.0, 0.0, 3.0]] * 3)
    d = np.array([[0.0, 0.0, -1.0], [0.9, 0.0, -1.0], [0.0, 0.0, 1.0]])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    np.testing.assert_array_equal(rays_inside_room(o, d), [True, False, False])
    with pytest.raises(ValueError, match="odd"):
        seam_cameras(None, 1, 32, 0)


def test_open_cylinder_inside_is_lit(scenes, tiny_camera):
    """textured_room's cylinder is an open tube; seen from above, its inside gets light (two-sided)."""
    from rrf.scene.camera import primary_rays
    from rrf.scene.gbuffer import trace_gbuffer
    from rrf.scene.reference import trace_paths

    sc = scenes("textured_room")
    # from above the opening onto the far inside wall (one-sided: all 81 pixels black at 64 spp)
    cam = tiny_camera(origin=(0.5, 0.4, -0.25), target=(0.5, -0.6, -0.63), fov=4.0, width=9, height=9)
    g = trace_gbuffer(sc, cam).gbuffer
    tube = g.object_id == sc.object_ids.index("cylinder")
    assert tube.all()
    o, d = primary_rays(cam)
    L = trace_paths(sc, o, d, 64, seed=0, max_depth=-1).reshape(9, 9, 3)
    assert (L[tube].max(axis=1) > 0).all()
