"""Movable spot lights (rrf.scene.spot_lights, rrf.scene.poses): a spot's pose applied to the
Mitsuba scene equals a scene written with the spot at that pose; its pose is a model input; its
direct light stays exact; one-line refusals of poses outside the range and of ids that are neither
a shape nor a spot light."""
from __future__ import annotations

import numpy as np
import pytest

from rrf.scene.camera import make_camera

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

SPOT = {"object": "spot", "translation": [[-0.5, 0.0, -0.5], [0.5, 0.0, 0.5]], "angle": [-40.0, 40.0]}
ORIGIN, TARGET = np.array([0.6, 2.3, 0.8]), np.array([-0.8, 0.6, -2.5])  # spot_room.xml's lookat


@pytest.fixture(scope="module")
def room(mi, data_dir):
    from rrf.scene.load import load_scene

    if not mi.variant().startswith("llvm"):
        pytest.skip("fixed lights need a vectorised Mitsuba variant")
    return load_scene("xml", str(data_dir / "scenes" / "lights" / "spot_room.xml"))


def _posed_xml(src: str, offset, angle_deg: float) -> str:
    """spot_room.xml with its spot's lookat moved by hand: the origin offset, the aim turned by
    ``angle_deg`` about the vertical (y) axis through the origin (x' = x cos + z sin, z' = -x sin + z cos)."""
    a = np.radians(angle_deg)
    d = TARGET - ORIGIN
    d = np.array([d[0] * np.cos(a) + d[2] * np.sin(a), d[1], -d[0] * np.sin(a) + d[2] * np.cos(a)])
    o = ORIGIN + np.asarray(offset, np.float64)
    fmt = lambda v: ", ".join(f"{x:.9g}" for x in v)  # noqa: E731
    old = 'origin="0.6, 2.3, 0.8" target="-0.8, 0.6, -2.5"'
    assert old in src
    return src.replace(old, f'origin="{fmt(o)}" target="{fmt(o + d)}"')


def test_a_spot_pose_equals_the_scene_written_at_that_pose(mi, room, data_dir, tmp_path):
    """The declared spot moved to a pose renders (G-buffer direct light, exact, and Mitsuba's own
    16-spp path tracer at the same seed) as the file with its lookat moved there by hand: within
    float noise (the transform's float32 rounding), and far from the rest pose's image."""
    from rrf.scene.gbuffer import render_gbuffer
    from rrf.scene.load import load_scene
    from rrf.scene.poses import declare, set_poses
    from rrf.scene.reference import render_reference

    declare(room, [SPOT])
    cam = make_camera((0.0, 1.3, 1.9), (0.0, 0.6, -1.2), (0, 1, 0), 65.0, 32, 32)
    _, rest = render_gbuffer(room, cam)
    offset, angle = [0.35, 0.0, -0.4], 22.0
    set_poses(room, {"spot": (offset, angle)})
    try:
        g, ours = render_gbuffer(room, cam)
        ours_pt = render_reference(room, cam, 16, seed=3).full
    finally:
        room.reset_poses()
    path = tmp_path / "spot_room.xml"
    path.write_text(_posed_xml((data_dir / "scenes" / "lights" / "spot_room.xml").read_text(), offset, angle))
    (tmp_path / "spot_room.boxes.json").write_text((data_dir / "scenes" / "lights" / "spot_room.boxes.json").read_text())
    written = load_scene("xml", str(path))
    _, theirs = render_gbuffer(written, cam)
    theirs_pt = render_reference(written, cam, 16, seed=3).full
    hit = g.hit
    scale = float(theirs[hit].max())
    assert scale > 0 and (theirs[hit].max(1) == 0).any()  # the cone lights part of the view
    assert np.abs(ours - theirs).max() <= 1e-4 * scale
    assert np.abs(ours_pt - theirs_pt).mean() <= 1e-4 * float(theirs_pt.mean())
    assert np.abs(ours - rest).mean() > 0.05 * float(np.abs(rest).mean())  # the pose changed the light


def test_the_spot_pose_is_a_model_input_and_its_light_is_movable(mi, room):
    """The declared spot gets the pose attribute (offset and angle mapped to [-1, 1]) read from the
    scene, is marked movable among the lights, keeps the scene's lights fixed (no light position)
    and has no pixels to localize."""
    from rrf.scene.gbuffer import render_gbuffer
    from rrf.scene.lights import with_movable_shapes
    from rrf.scene.poses import attribute_names, declare, describe, localize, pose_columns, set_poses

    declare(room, [SPOT])
    assert attribute_names(room) == ["pose_spot"]
    assert [(lt.kind, lt.movable) for lt in with_movable_shapes(room.lights, room.movable)] == [("spot", True)]
    assert room.fixed_lights
    np.testing.assert_allclose(room.movable["spot"].pivot, ORIGIN, atol=1e-6)
    assert describe(room)["spot"]["light"] == "spot"
    set_poses(room, {"spot": ([0.5, 0.0, -0.25], 15.0)})
    try:
        np.testing.assert_allclose(pose_columns(room, ["pose_spot"])["pose_spot"], [1.0, 0.0, -0.5, 0.375], atol=1e-6)
        g, _ = render_gbuffer(room, make_camera((0.0, 1.3, 1.9), (0.0, 0.6, -1.2), (0, 1, 0), 65.0, 8, 8), with_direct=False)
        local = localize(room, g)
        assert np.array_equal(local.position, g.position) and np.array_equal(local.normal, g.normal)
    finally:
        room.reset_poses()
    assert np.array_equal(room.transform_of("spot"), np.eye(4))


def test_a_spot_pose_outside_its_range_is_refused(mi, room):
    from rrf.scene.poses import declare, set_poses

    declare(room, [SPOT])
    for pose in (([0.0, 0.0, 0.6], 0.0), ([0.0, 0.1, 0.0], 0.0), ([0.0, 0.0, 0.0], 41.0)):
        with pytest.raises(ValueError) as e:
            set_poses(room, {"spot": pose})
        msg = str(e.value)
        assert "\n" not in msg and "pose of spot" in msg and "outside its declared range" in msg
    assert np.array_equal(room.transform_of("spot"), np.eye(4))  # nothing moved


def test_a_movable_id_that_is_neither_a_shape_nor_a_spot_is_refused(mi, room, data_dir):
    from rrf.scene.load import load_scene
    from rrf.scene.poses import declare

    with pytest.raises(ValueError) as e:
        declare(room, [{**SPOT, "object": "lamp"}])
    msg = str(e.value)
    assert "\n" not in msg and "has no object 'lamp' and no spot light" in msg and "spot lights: spot" in msg
    point = load_scene("xml", str(data_dir / "scenes" / "lights" / "cornell_mm_point.xml"))
    with pytest.raises(ValueError) as e:
        declare(point, [{**SPOT, "object": "light"}])
    msg = str(e.value)
    assert "\n" not in msg and "is a point light" in msg and "scene.light_box" in msg


def test_a_moved_spot_keys_its_references_apart(mi, room):
    """The reference cache's key follows the spot's pose (and a scene at rest keeps its key)."""
    from rrf.scene.poses import declare, set_poses
    from rrf.scene.reference_cache import reference_key

    declare(room, [SPOT])
    cam = make_camera((0.0, 1.3, 1.9), (0.0, 0.6, -1.2), (0, 1, 0), 65.0, 8, 8)
    at_rest = reference_key(room, cam, 16, 0)
    set_poses(room, {"spot": ([0.1, 0.0, 0.0], 0.0)})
    try:
        moved = reference_key(room, cam, 16, 0)
    finally:
        room.reset_poses()
    assert moved != at_rest and reference_key(room, cam, 16, 0) == at_rest


def test_training_targets_are_mitsubas_with_the_spot_at_the_views_pose(mi, room, data_dir, tmp_path):
    """A training view's indirect targets are those of the file written with the spot at the pose
    the view drew (read back from its pose columns): the same rays, seed and spp, so equal up to the
    float rounding of the two transforms; the spot is back at rest afterwards."""
    from rrf.scene.gbuffer import trace_gbuffer
    from rrf.scene.load import load_scene
    from rrf.scene.poses import declare
    from rrf.scene.reference import trace_paths
    from rrf.scene.training_data import View, shaded_pixels, view_samples

    declare(room, [SPOT])
    cam = make_camera((0.0, 1.3, 1.9), (0.0, 0.6, -1.2), (0, 1, 0), 65.0, 12, 12)
    s = view_samples(room, View(np.asarray(room.light_position), cam, 0, 0), 16, 7)
    assert np.array_equal(room.transform_of("spot"), np.eye(4))
    col = s["pose_spot"][0].astype(np.float64)
    r = room.movable["spot"]
    lo, hi = np.r_[r.translation[0], r.angle[0]], np.r_[r.translation[1], r.angle[1]]
    pose = 0.5 * (lo + hi) + col * 0.5 * (hi - lo)
    assert abs(col[3]) > 0.05 and np.abs(col[[0, 2]]).max() > 0.05  # a pose away from rest
    path = tmp_path / "spot_room.xml"
    path.write_text(_posed_xml((data_dir / "scenes" / "lights" / "spot_room.xml").read_text(), pose[:3], pose[3]))
    (tmp_path / "spot_room.boxes.json").write_text((data_dir / "scenes" / "lights" / "spot_room.boxes.json").read_text())
    written = load_scene("xml", str(path))
    tv = trace_gbuffer(written, cam)
    hit = shaded_pixels(written, tv.gbuffer)
    o, d = tv.origins[hit], tv.dirs[hit]
    target = trace_paths(written, o, d, 16, 7, -1) - trace_paths(written, o, d, 16, 7, 2)
    np.testing.assert_array_equal(np.nonzero(hit)[0], s["pixel"])
    assert np.abs(s["target"] - target).mean() <= 1e-3 * np.abs(target).mean()
