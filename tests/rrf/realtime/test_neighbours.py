"""rrf.realtime.neighbours: a neighbour's unset parts are this frame's, nothing set means no flow, and its
poses reach the flow as the scene would hold them (rrf.scene.motion.poses_with against set_pose)."""
import numpy as np
import pytest

from rrf.realtime.neighbours import REST, flow_to, neighbour_from_config
from rrf.scene.camera import make_camera
from rrf.scene.flow import motion_flow

CAM = make_camera([0.0, 0.0, 3.9], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 40.0, 16, 12)
LIGHTS = np.array([[0.0, 0.6, 0.0]])
EMPTY = {"origin": None, "target": None, "up": None, "fov": None}


@pytest.fixture()
def scene(mi):
    from rrf.scene.load import load_scene
    from rrf.scene.poses import declare

    return declare(load_scene("cornell_box"), [{"object": "small-box", "translation": [[0, 0, 0], [0, 0, 0.32]], "angle": [0, 40]}])


def test_nothing_set_is_no_neighbour(scene):
    assert neighbour_from_config("next", EMPTY, None, [], scene, CAM, LIGHTS, {}) is None


def test_unset_parts_are_this_frames(scene):
    now = {"small-box": ([0.0, 0.0, 0.1], 5.0)}
    nb = neighbour_from_config("next", {**EMPTY, "origin": [0.1, 0.0, 3.9]}, None, [], scene, CAM, LIGHTS, now)
    np.testing.assert_array_equal(nb.camera.origin, [0.1, 0.0, 3.9])
    np.testing.assert_array_equal(nb.camera.target, CAM.target)
    np.testing.assert_array_equal(nb.camera.up, CAM.up)
    assert (nb.camera.fov, nb.camera.width, nb.camera.height) == (CAM.fov, CAM.width, CAM.height)
    np.testing.assert_array_equal(nb.lights, LIGHTS)
    assert nb.poses == now  # an unlisted object keeps this frame's pose
    nb = neighbour_from_config("prev", EMPTY, [0.2, 0.5, 0.0], [{"object": "small-box", "translation": [0, 0, 0.2], "angle": 9}],
                               scene, CAM, LIGHTS, {})
    np.testing.assert_array_equal(nb.lights, [[0.2, 0.5, 0.0]])
    np.testing.assert_array_equal(nb.poses["small-box"][0], [0, 0, 0.2])
    assert nb.poses["small-box"][1] == 9.0


def test_an_unlisted_object_at_rest_stays_at_rest(scene):
    nb = neighbour_from_config("next", {**EMPTY, "fov": 35.0}, None, [], scene, CAM, LIGHTS, {})
    assert nb.poses == {"small-box": REST}


def test_the_flow_sees_the_neighbours_poses_as_set_pose_leaves_them(scene):
    from rrf.scene.gbuffer import render_gbuffer
    from rrf.scene.poses import set_poses

    g, _ = render_gbuffer(scene, CAM, with_direct=False)
    now = scene.poses.copy()
    nb = neighbour_from_config("next", EMPTY, None, [{"object": "small-box", "translation": [0, 0, 0.2], "angle": 20}],
                               scene, CAM, LIGHTS, {})
    flow = flow_to(scene, g, CAM, nb)
    np.testing.assert_array_equal(scene.poses, now)  # the scene did not move
    set_poses(scene, {"small-box": ([0, 0, 0.2], 20.0)})
    try:
        np.testing.assert_array_equal(flow, motion_flow(g, CAM, nb.camera, now, scene.poses))
    finally:
        scene.reset_poses()
    assert np.abs(flow[..., :2]).max() > 0.5  # the box moved on screen
