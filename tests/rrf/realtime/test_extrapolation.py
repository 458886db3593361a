"""rrf.realtime.extrapolation: points inside, on and outside the training boxes, one warning per
quantity outside, flags for the frame's JSON."""
import numpy as np
import pytest

from rrf.realtime.extrapolation import extrapolation, outside_box

BOXES = {
    "light_box": np.array([[-0.5, 0.35, -0.5], [0.5, 0.75, 0.5]]),
    "camera_box": np.array([[-0.4, -0.3, 3.0], [0.4, 0.3, 3.9]]),
    "target_box": np.array([[-0.25, -0.35, -0.25], [0.25, 0.15, 0.25]]),
}
INSIDE = dict(lights=[[0.0, 0.6, 0.0]], origin=[0.0, 0.0, 3.5], target=[0.0, 0.0, 0.0])
RANGES = {"box": (np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.32]]), np.array([0.0, 40.0]))}


@pytest.mark.parametrize("point, outside", [
    ([0.0, 0.5, 0.0], False),  # inside
    ([0.5, 0.75, -0.5], False),  # a corner: on the box
    ([-0.5, 0.35, 0.1], False),  # on a face
    ([0.5 + 1e-3, 0.5, 0.0], True),  # just beyond a face
    ([5.0, 5.0, 5.0], True),
    ([0.0, 0.2, 0.0], True),  # below on one axis only
])
def test_outside_box_counts_the_faces_as_inside(point, outside):
    assert bool(outside_box(point, BOXES["light_box"])[0]) is outside


def test_outside_box_works_per_point_in_any_dimension():
    box4 = np.array([[0, 0, 0, 0], [1, 1, 1, 40]], np.float64)
    pts = np.array([[0.5, 0.5, 0.5, 20], [0.5, 0.5, 0.5, 41], [1, 1, 1, 40]], np.float64)
    np.testing.assert_array_equal(outside_box(pts, box4), [False, True, False])


def test_a_view_inside_every_box_is_not_flagged():
    flags, warnings = extrapolation(BOXES, **INSIDE, poses={"box": ([0, 0, 0.32], 40.0)}, pose_ranges=RANGES)
    assert flags == {"light": False, "camera": False, "pose": {"box": False}} and warnings == []


def test_a_light_outside_its_box_gives_one_line_and_a_flag():
    flags, warnings = extrapolation(BOXES, **{**INSIDE, "lights": [[0.0, 0.6, 0.0], [5, 5, 5]]})
    assert flags == {"light": True, "camera": False, "pose": {}}
    assert warnings == ["light [5,5,5] is outside the trained light box [[-0.5,0.35,-0.5],[0.5,0.75,0.5]]: "
                        "the RRF extrapolates"]


@pytest.mark.parametrize("key, value, words", [
    ("origin", [0.0, 0.0, 5.0], "camera origin [0,0,5] is outside the trained camera box"),
    ("target", [0.0, 1.0, 0.0], "camera target [0,1,0] is outside the trained target box"),
])
def test_a_camera_origin_or_target_outside_its_box_flags_the_camera(key, value, words):
    flags, warnings = extrapolation(BOXES, **{**INSIDE, key: value})
    assert flags["camera"] is True and flags["light"] is False
    assert len(warnings) == 1 and warnings[0].startswith(words) and warnings[0].endswith("the RRF extrapolates")


def test_a_pose_outside_its_range_is_flagged_and_undeclared_objects_are_skipped():
    flags, warnings = extrapolation(BOXES, **INSIDE, poses={"box": ([0, 0, 0.1], 45.0), "other": ([9, 9, 9], 0.0)},
                                    pose_ranges=RANGES)
    assert flags["pose"] == {"box": True}
    assert len(warnings) == 1 and warnings[0].startswith("pose of box (translation [0,0,0.1], angle 45 deg) is outside")


@pytest.mark.parametrize("fov, outside", [(40.0, False), (32.0, False), (48.0, False), (31.9, True), (90.0, True)])
def test_a_fov_outside_the_training_views_range_flags_the_camera(fov, outside):
    flags, warnings = extrapolation(BOXES, **INSIDE, fov=fov, fov_range=(32.0, 48.0))
    assert flags["camera"] is outside and len(warnings) == int(outside)
    if outside:
        assert warnings[0].startswith(f"camera fov {fov:g} deg is outside the trained fov range [32,48]")
    assert extrapolation(BOXES, **INSIDE, fov=90.0, fov_range=None)[0]["camera"] is False  # range unknown: not checked


def test_the_trained_fov_range_follows_the_runs_layout(scenes):
    from rrf.realtime.extrapolation import trained_fov_range
    from rrf.scene.training_data import fov_range_of

    sc = scenes("cornell_box")
    assert trained_fov_range(sc, {"coverage": {"train": {"layout": "independent"}}}) == fov_range_of(sc)
    assert trained_fov_range(sc, {"coverage": {"train": {"layout": "independent"}},
                                  "scene_config": {"fov_range": [30.0, 35.0]}}) == (30.0, 35.0)
    f = float(sc.defaults.camera_fov)
    assert trained_fov_range(sc, {"coverage": {"train": {"layout": "grid"}}}) == (f, f)
    assert trained_fov_range(sc, {}) is None
