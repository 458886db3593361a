"""One launch for several scene states (rrf.scene.interval_trace) against moving the scene to each
state and tracing there (gbuffer.trace_rows + direct_rows), on the Cornell box with the main job's
motion: the camera slides, the point light moves, the small box slides and turns.

Tolerances: a hit on the static part is the same Mitsuba computation on the same ray, so every
G-buffer field is bit-identical there; a hit on the moving box is traced in its rest frame and carried
back, so position and depth agree to 2e-5 (float32 rounding of coordinates ~1, 1e-7, grows along the
surface at grazing hits on the box's silhouette: up to 7e-6 seen; a pixel here is ~0.04) and the normal to 1e-6.
Direct light is the same formula evaluated by hand (BSDF * cos * I / r^2), rtol 1e-5 and atol 1e-6 where
the hit objects agree (max 4 in this room)."""
import numpy as np
import pytest

from rrf.scene import gbuffer as gb
from rrf.scene import interval_trace as it
from rrf.scene.load import load_scene
from rrf.scene.motion import apply_state, default_motion, object_pivot, state_at

W, H = 48, 40


@pytest.fixture(scope="module")
def room():
    scene = load_scene("cornell_box")
    motion = default_motion(scene, W, H, 0.35, 0.3, 0.3)
    pivot = object_pivot(scene, motion.object_id)
    yield scene, motion, pivot
    apply_state(scene, state_at(motion, 0.0, pivot))


def _per_state(scene, st, pixels):
    apply_state(scene, st)
    view = gb.trace_rows(scene, st.camera, pixels)
    return view.gbuffer, gb.direct_rows(scene, view)


def _box_edge_pixels(scene, motion, pivot, us) -> np.ndarray:
    """Pixels the box covers in some of the states ``us`` and not in others (plus a spread)."""
    box = scene.object_index("small-box")
    cover = []
    for u in us:
        st = state_at(motion, u, pivot)
        apply_state(scene, st)
        cover.append(gb.trace_gbuffer(scene, st.camera).gbuffer.object_id.reshape(-1) == box)
    cover = np.array(cover)
    return np.flatnonzero((cover.any(0) & ~cover.all(0)) | (np.arange(W * H) % 7 == 0))


def _compare(scene, g_ref, d_ref, rows):
    box = scene.object_index("small-box")
    oid_ref, oid = g_ref.object_id.reshape(-1), rows.gbuffer.object_id.reshape(-1)
    agree = oid_ref == oid
    assert agree.mean() >= 0.995, f"{(~agree).sum()} of {agree.size} rays hit another object"
    static = agree & (oid_ref != box)
    on_box = agree & (oid_ref == box)
    for name in g_ref._fields:
        a, b = (getattr(g, name).reshape(len(oid), -1) for g in (g_ref, rows.gbuffer))
        np.testing.assert_array_equal(a[static], b[static], err_msg=name)
        if name in ("position", "depth"):
            np.testing.assert_allclose(b[on_box], a[on_box], rtol=0, atol=2e-5, err_msg=name)
        elif name == "normal":
            np.testing.assert_allclose(b[on_box], a[on_box], rtol=0, atol=1e-6, err_msg=name)
        else:
            np.testing.assert_array_equal(a[on_box], b[on_box], err_msg=name)
    np.testing.assert_allclose(rows.direct[agree], d_ref[agree], rtol=1e-5, atol=1e-6)
    return on_box


def test_one_launch_equals_moving_the_scene_to_each_state(room):
    scene, motion, pivot = room
    us = (0.1, 0.35, 0.6, 0.9)  # far apart: the box moves several pixels between them
    pixels = _box_edge_pixels(scene, motion, pivot, us)
    sts = [state_at(motion, u, pivot) for u in us]
    refs = [_per_state(scene, st, pixels) for st in sts]
    apply_state(scene, state_at(motion, 1.0, pivot))  # as after the next I-frame
    rows = it.trace_states(scene, [(st.camera, st.light, st.poses) for st in sts], [pixels] * len(sts))
    assert len(rows) == len(sts)
    boxes = [_compare(scene, g, d, r) for (g, d), r in zip(refs, rows)]
    # the same pixel hits the moving box in one state and the static room in another
    assert (np.any(boxes, axis=0) & ~np.all(boxes, axis=0)).sum() >= 5
    # the box casts shadows that move: some static pixels are lit in one state and dark in another
    lit = np.array([r.direct.sum(1) > 0 for r in rows])
    assert (lit.any(0) & ~lit.all(0)).sum() >= 1
    np.testing.assert_array_equal(rows[0].pixels, pixels)


def test_each_state_keeps_its_own_pixels_and_empty_ones(room):
    scene, motion, pivot = room
    sts = [state_at(motion, u, pivot) for u in (0.6, 0.7, 0.8)]
    pix = [np.array([5, 900, 1700]), np.zeros(0, np.int64), np.arange(0, W * H, 11)]
    refs = [_per_state(scene, st, p) for st, p in zip(sts, pix) if p.size]
    rows = it.trace_states(scene, [(st.camera, st.light, st.poses) for st in sts], pix)
    assert rows[1].pixels.size == 0 and rows[1].direct.shape == (0, 3) and rows[1].gbuffer.depth.shape == (0, 1)
    for (g, d), r in zip(refs, (rows[0], rows[2])):
        _compare(scene, g, d, r)


def test_a_unit_off_rest_that_no_state_names_is_at_rest_in_every_state(room):
    """A state that does not name an object has it at rest (motion.apply_state): the large box,
    moved in the scene now, is traced at rest."""
    scene, motion, pivot = room
    st = state_at(motion, 0.5, pivot)
    M = np.eye(4)
    M[:3, 3] = [0.0, 0.0, 0.2]
    apply_state(scene, st)
    scene.set_pose("large-box", M)
    assert "large-box" in it.moving_units(scene, [(st.camera, st.light, st.poses)])
    pix = np.arange(0, W * H, 3)
    rows = it.trace_states(scene, [(st.camera, st.light, st.poses)], [pix])[0]
    g, d = _per_state(scene, st, pix)  # apply_state puts the large box back at rest
    _compare(scene, g, d, rows)


def test_the_static_part_follows_a_static_shape_that_moved_in_between(room):
    """The cached static part is rebuilt when a static shape's geometry changed (its vertex buffer)."""
    scene, motion, pivot = room
    st = state_at(motion, 0.5, pivot)
    pix = np.arange(0, W * H, 5)
    it.trace_states(scene, [(st.camera, st.light, st.poses)], [pix])
    M = np.eye(4)
    M[:3, 3] = [0.05, 0.0, 0.0]
    scene.set_pose("large-box", M)
    scene.set_pose("large-box", np.eye(4))  # back at rest, with new vertex buffers
    rows = it.trace_states(scene, [(st.camera, st.light, st.poses)], [pix])[0]
    _compare(scene, *_per_state(scene, st, pix), rows)


def test_scenes_it_does_not_cover_are_named():
    from tests.paths import DATA_DIR
    from tests.rrf.scene.test_xml_features import BOXES

    cornell = load_scene("cornell_box")
    assert it.unsupported(cornell, ["small-box"]) is None and it.unsupported(cornell, []) is None
    room = load_scene("textured_room")
    assert "not a mesh" in it.unsupported(room, ["sphere"])  # a sphere moves by its to_world
    crates = load_scene("xml", str(DATA_DIR / "scenes" / "instances.xml"), **BOXES)
    assert "instances" in it.unsupported(crates, [crates.handle_of("crate-a")])
    beside = load_scene("xml", str(DATA_DIR / "scenes" / "point_beside_area.xml"), **BOXES)
    assert "point light" in it.unsupported(beside, [])
    st = state_at(default_motion(room, W, H, 0.35, 0.3, 0.3), 0.5)
    with pytest.raises(ValueError, match="interval trace of scene textured_room: moving object 'sphere' is not a mesh"):
        it.trace_states(room, [(st.camera, st.light, {"sphere": np.eye(4)})], [np.arange(4)])


def test_a_camera_and_light_motion_stacks_the_states_rays_on_the_whole_scene(room):
    """Nothing moves rigidly (every object at rest, no pose named): one launch on the static part
    alone, each ray from its own camera and lit from its own light; bit-identical G-buffer."""
    scene, motion, pivot = room
    sts = [state_at(motion, u, pivot)._replace(poses={}) for u in (0.2, 0.6, 0.9)]
    apply_state(scene, sts[-1])
    assert it.moving_units(scene, [(st.camera, st.light, st.poses) for st in sts]) == []
    pix = np.arange(1, W * H, 4)
    refs = [_per_state(scene, st, pix) for st in sts]
    rows = it.trace_states(scene, [(st.camera, st.light, st.poses) for st in sts], [pix] * 3)
    for (g, d), r in zip(refs, rows):  # the box at rest is part of the static scene here
        np.testing.assert_allclose(r.direct, d, rtol=1e-5, atol=1e-6)
        for name in g._fields:
            np.testing.assert_array_equal(getattr(g, name), getattr(r.gbuffer, name), err_msg=name)
