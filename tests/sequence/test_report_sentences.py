"""The animate report says what its run did: what the motion moves (sequence.main_job.moving_parts) and
whether the model takes the moving object's pose as an input (its attributes), not what the scene declares."""
import pytest

from rrf.scene.motion import Motion
from sequence.main_job import moving_parts
from sequence.report import bframe_error_sentence, motion_sentence

POSED = ["position", "light", "to_light", "normal", "diffuse", "pose_small-box"]
STATIC = POSED[:-1]
ALL_MOVE = {"camera": True, "light": True, "object": "small-box"}


def _motion(**kw):
    base = dict(cam_origin=((0, 0, 3.9), (0.1, 0, 3.9)), cam_target=((0, 0, 0), (0, 0, 0)), light=((0, 0.6, 0), (0.1, 0.6, 0)),
                object_id="small-box", object_translation=((0, 0, 0), (0, 0, 0.3)), object_angle_deg=(0.0, 36.0))
    return Motion(**{**base, **kw})


@pytest.mark.parametrize("kw, expect", [
    ({}, ALL_MOVE),
    ({"light": ((0, 0.6, 0), (0, 0.6, 0))}, {**ALL_MOVE, "light": False}),
    ({"cam_origin": ((0, 0, 3.9), (0, 0, 3.9))}, {**ALL_MOVE, "camera": False}),
    ({"object_translation": ((0, 0, 0), (0, 0, 0)), "object_angle_deg": (0.0, 0.0)}, {**ALL_MOVE, "object": None}),
    ({"object_translation": ((0, 0, 0), (0, 0, 0))}, ALL_MOVE),  # turning only still moves it
    ({"object_id": None}, {**ALL_MOVE, "object": None}),
])
def test_moving_parts_reads_the_motion(kw, expect):
    assert moving_parts(_motion(**kw)) == {**expect, "objects": [expect["object"]] if expect["object"] else []}


def test_every_moving_object_is_listed_and_its_pixels_reported():
    """Two declared objects move (``others``); the sentence names both with their measured pixel
    motion, the camera's and the light's, and claims nothing about the indirect light."""
    m = _motion(others=(("crate", ((0, 0, 0), (0.1, 0, 0)), (0.0, 0.0), (0.0, 0.0, 0.0)),
                        ("still", ((0, 0, 0), (0, 0, 0)), (5.0, 5.0), (0.0, 0.0, 0.0))))
    moving = moving_parts(m)
    assert moving["objects"] == ["small-box", "crate"] and moving["object"] == "small-box"
    pm = {"camera_px": 4.06, "objects": {"small-box": {"px": 12.34, "pixels": 900}, "crate": {"px": 2.0, "pixels": 40}},
          "light_world": 300.0, "light_scene_units": 0.3}
    text = motion_sentence({"moving": moving, "attributes": POSED, "pixel_motion": pm})
    assert text.startswith("In this sequence the camera, the light, object small-box and object crate move.")
    for words in ("static surfaces by 4.1 px", "small-box moves by 12.3 px with the camera held (over 900 of its pixels)",
                  "crate moves by 2.0 px", "light moves 300 world units (0.3 scene units)",
                  "takes the moving object's pose as an input (pose_small-box)",
                  "trained with crate at rest, without its pose as an input"):
        assert words in text, (words, text)
    assert "follows" not in text


def test_a_run_trained_with_the_pose_says_the_pose_is_an_input():
    text = motion_sentence({"moving": ALL_MOVE, "attributes": POSED})
    assert text.startswith("In this sequence the camera, the light and object small-box move.")
    assert "takes the moving object's pose as an input (pose_small-box)" in text


def test_a_run_trained_without_poses_says_the_object_is_not_an_input():
    text = motion_sentence({"moving": ALL_MOVE, "attributes": STATIC,
                            "movable": {"small-box": {"translation": [[0, 0, 0], [0, 0, 0.32]], "angle": [0, 40]}}})
    assert "takes the moving object's pose as an input" not in text  # the scene's declaration is not the model's input
    assert "trained with small-box at rest, without its pose as an input" in text and "extrapolated" in text


@pytest.mark.parametrize("attributes, words", [
    (STATIC, "No object moves: the geometry is static"),
    (POSED, "No object moves (small-box, whose pose the model takes as an input, stays at rest)"),
])
def test_a_sequence_where_no_object_moves_says_so(attributes, words):
    text = motion_sentence({"moving": {"camera": True, "light": False, "object": None}, "attributes": attributes})
    assert text.startswith("In this sequence the camera moves.") and words in text and "pose as an input (" not in text


def test_nothing_moving_and_the_light_only_when_it_moves():
    assert motion_sentence({"moving": {"camera": False, "light": False, "object": None}, "attributes": POSED}) == \
        "Nothing moves in this sequence."
    still = {"camera": True, "light": False, "object": None}
    assert "moving light" not in bframe_error_sentence({"moving": still})
    assert "moving light's shadows" in bframe_error_sentence({"moving": ALL_MOVE})
    assert bframe_error_sentence({"moving": ALL_MOVE, "color_tol": 0.3}).endswith("rejection rules hand to the renderer.")
    assert bframe_error_sentence({"moving": ALL_MOVE, "color_tol": 0.0, "silhouettes": "nearer"}).endswith("light's shadows).")


def test_several_point_lights_name_the_one_that_moves_and_the_ones_that_stay():
    """With several point lights the motion moves some of them (``moving["lights"]``, each movable one's
    path in ``light``); the sentence names the moving lights with their measured distance and the
    fixed ones as staying."""
    from types import SimpleNamespace

    specs = (SimpleNamespace(name="warm", movable=False), SimpleNamespace(name="cool", movable=True))
    m = _motion(light=(((330, 440, 300),), ((340, 440, 305),)), object_id=None)
    moving = moving_parts(m, SimpleNamespace(point_lights=specs))
    assert moving["lights"] == ["cool"] and moving["fixed_lights"] == ["warm"] and moving["light"]
    pm = {"camera_px": 1.0, "objects": {}, "light_world": 11.18, "light_scene_units": 0.04,
          "lights": {"cool": {"world": 11.18, "scene_units": 0.04}}}
    text = motion_sentence({"moving": moving, "attributes": STATIC, "pixel_motion": pm})
    assert text.startswith("In this sequence the camera and point light cool move."), text
    assert "point light cool moves 11.18 world units (0.04 scene units) inside its box" in text
    assert "point light warm stays where the file places it" in text and "the light moves" not in text
    still = moving_parts(_motion(light=(((330, 440, 300),), ((330, 440, 300),)), object_id=None), SimpleNamespace(point_lights=specs))
    assert still["lights"] == [] and still["fixed_lights"] == ["warm", "cool"] and not still["light"]
