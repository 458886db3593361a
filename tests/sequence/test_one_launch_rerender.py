"""The B-frames' re-render both ways (sequence.run.RerenderFallback): one Mitsuba launch for the
interval's frames, nothing moved, against moving the scene to each B-frame and tracing it; the same
images (direct + RRF indirect) to rtol 1e-5, atol 1e-6 where the per-frame traces hit the same
objects (all masked pixels in these cases), with a model that takes the moving box's pose as input
(its points enter in the box's rest frame) and the light's position; and the per-frame path where
the one launch does not apply."""
import numpy as np
import pytest

from rrf.scene.load import load_scene
from rrf.scene.motion import apply_state, default_motion, object_pivot, state_at
from rrf.scene.poses import declare
from sequence.run import rerender_fallback
from tests.random_models import random_rrf

W, H = 40, 32
ATT = (("position", 3), ("light", 3), ("normal", 3), ("diffuse", 3), ("pose_small-box", 4))


@pytest.fixture(scope="module")
def posed_room():
    scene = load_scene("cornell_box")
    declare(scene, [{"object": "small-box", **scene.defaults.movable_ranges["small-box"]}])
    motion = default_motion(scene, W, H, 0.35, 0.3, 0.3)
    pivot = object_pivot(scene, motion.object_id)
    yield scene, random_rrf(ATT), motion, pivot
    apply_state(scene, state_at(motion, 0.0, pivot))


def _masks(scene, motion, pivot, u0, u1, alphas):
    """Per B-frame: the pixels of the box's outline in any of the frames (the box hit in one frame,
    the room in another) and a spread."""
    from rrf.scene.gbuffer import trace_gbuffer

    box = scene.object_index("small-box")
    cover = []
    for a in alphas:
        st = state_at(motion, u0 + a * (u1 - u0), pivot)
        apply_state(scene, st)
        cover.append(trace_gbuffer(scene, st.camera).gbuffer.object_id == box)
    cover = np.array(cover)
    edge = cover.any(0) & ~cover.all(0)
    assert edge.sum() >= 5
    spread = (np.arange(W * H) % 9 == 0).reshape(H, W)
    return [edge | spread for _ in alphas], edge


def test_one_launch_equals_the_per_frame_rerender(posed_room):
    scene, model, motion, pivot = posed_room
    u0, u1, alphas = 0.1, 0.9, [0.2, 0.5, 0.8]  # far apart: the box and the light move
    masks, edge = _masks(scene, motion, pivot, u0, u1, alphas)
    masks[1] = masks[1] & (np.arange(W * H).reshape(H, W) % 2 == 0)  # a frame of its own pixel count
    apply_state(scene, state_at(motion, u1, pivot))
    calls_one, calls_frame = [], []
    one, cost_one = rerender_fallback(scene, model, motion, pivot, u0, u1, calls_one, one_launch=True).many(masks, alphas)
    frame, cost_frame = rerender_fallback(scene, model, motion, pivot, u0, u1, calls_frame, one_launch=False).many(masks, alphas)
    for m, a, b in zip(masks, one, frame):
        assert np.abs(b[m]).max() > 0 and np.all(a[~m] == 0)
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    assert all("launch_ms" in c["stages_ms"] and c["stages_ms"]["frames_in_launch"] == 3 for c in calls_one)
    assert all("move_ms" in c["stages_ms"] and "launch_ms" not in c["stages_ms"] for c in calls_frame)
    assert all(c > 0 for c in cost_one + cost_frame)
    assert [c["pixels"] for c in calls_one] == [int(m.sum()) for m in masks]


def test_the_per_frame_path_where_the_one_launch_does_not_apply():
    """A moving instance (a crate of a user-style XML scene, moved by its to_world): the fallback moves
    the scene to each frame, and its image is the full render's there."""
    from rrf.realtime.renderer import one_launch_refusal, render_frame
    from rrf.scene.motion import Motion
    from tests.paths import DATA_DIR
    from tests.rrf.scene.test_xml_features import BOXES

    scene = load_scene("xml", str(DATA_DIR / "scenes" / "instances.xml"), **BOXES)
    motion = Motion(cam_origin=((0.0, 1.0, 1.6), (0.1, 1.0, 1.6)), cam_target=((0.0, 0.2, 0.0), (0.0, 0.2, 0.0)),
                    light=((0.0, 1.5, 0.6), (0.2, 1.4, 0.8)), object_id="crate-a",
                    object_translation=((0.0, 0.0, 0.0), (0.0, 0.0, 0.25)), fov=50.0, width=W, height=H)
    pivot = object_pivot(scene, "crate-a")
    model = random_rrf((("position", 3), ("light", 3), ("normal", 3), ("diffuse", 3)), seed=3)
    st = state_at(motion, 0.3, pivot)
    assert "instances" in one_launch_refusal(scene, [(st.camera, st.light, st.poses)])
    calls = []
    mask = (np.arange(W * H) % 5 == 0).reshape(H, W)
    img = rerender_fallback(scene, model, motion, pivot, 0.2, 0.6, calls, one_launch=True)(mask, 0.25)
    assert "move_ms" in calls[0]["stages_ms"] and "launch_ms" not in calls[0]["stages_ms"]
    apply_state(scene, st)
    ref = render_frame(scene, model, st.camera, st.light[None]).rgb
    np.testing.assert_allclose(img[mask], ref[mask], rtol=1e-5, atol=1e-6)
    apply_state(scene, state_at(motion, 0.0, pivot))


def test_many_pixels_a_frame_take_the_per_frame_path(posed_room, monkeypatch):
    """Above ONE_LAUNCH_MAX_PIXELS a frame on average the per-frame path runs (its per-ray cost is lower)."""
    import sequence.run as seq_run

    scene, model, motion, pivot = posed_room
    masks = [(np.arange(W * H) % k == 0).reshape(H, W) for k in (2, 3)]
    monkeypatch.setattr(seq_run, "ONE_LAUNCH_MAX_PIXELS", int(sum(m.sum() for m in masks)) // 2 - 1)
    calls = []
    rerender_fallback(scene, model, motion, pivot, 0.2, 0.6, calls, one_launch=True).many(masks, [0.25, 0.75])
    assert all("move_ms" in c["stages_ms"] for c in calls)
    monkeypatch.setattr(seq_run, "ONE_LAUNCH_MAX_PIXELS", -(-int(sum(m.sum() for m in masks)) // 2))
    calls = []
    rerender_fallback(scene, model, motion, pivot, 0.2, 0.6, calls, one_launch=True).many(masks, [0.25, 0.75])
    assert all("launch_ms" in c["stages_ms"] for c in calls)
