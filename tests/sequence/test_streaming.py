"""The main job's sequence is made in display order, one I-frame interval at a time, and written as it
goes: memory holds two I-frames whatever the sequence's length (counted by weak references to the
frames the renderer returns), every frame's PNG and EXR are on disk, and the video is made from the
PNGs (one frame per shown frame)."""
import gc
import weakref

import numpy as np
import pytest

import sequence.run as seq_run
from frames import metrics
from frames.exr import read_frame
from reproject.params import SearchParams
from rrf.scene.load import load_scene
from rrf.scene.motion import apply_state, default_motion, object_pivot, state_at
from tests.random_models import random_rrf
from tests.rrf.realtime.test_static_shapes import ATT


@pytest.fixture(scope="module")
def scene_model_motion():
    scene = load_scene("cornell_box")
    motion = default_motion(scene, 24, 20, 0.6, 0.4, 0.3)
    yield scene, random_rrf(ATT), motion
    apply_state(scene, state_at(motion, 0.0, object_pivot(scene, motion.object_id)))


def test_a_long_sequence_holds_two_iframes_and_writes_every_frame(scene_model_motion, tmp_path, monkeypatch):
    from sequence.report import frame_png, write_video

    scene, model, motion = scene_model_motion
    alive, peak = [], [0]
    render = seq_run.render_frame

    def counting_render(*args, **kwargs):
        fr = render(*args, **kwargs)
        if kwargs.get("pixels") is None:  # full frames: the I-frames and the checked frames' renders (warm_up calls the renderer directly)
            gc.collect()
            alive[:] = [r for r in alive if r() is not None] + [weakref.ref(fr.direct)]
            peak[0] = max(peak[0], len(alive))
        return fr

    monkeypatch.setattr(seq_run, "render_frame", counting_render)
    frames, n = 17, 2  # 9 I-frames
    out = seq_run.render_sequence(scene, model, motion, frames, n, tmp_path, seq_run.BFrameSettings(SearchParams()),
                                  seq_run.ReferenceChecks(every=100, spp=2), progress=False)
    F = out["num_frames"]
    assert F == 17 and len(out["i_frames"]) == 9
    assert peak[0] <= 2, f"{peak[0]} full frames alive at once"  # the two I-frames of an interval
    assert sorted(out["shown"]) == out["reference_frames"]  # only the checked frames' images are kept
    for f in range(F):
        ch = read_frame(tmp_path / "frames" / f"frame_{f:04d}.exr")
        png = frame_png(tmp_path, f)
        assert png.shape == (20, 24, 3) and png.dtype == np.uint8
        if f % n == 0:  # an I-frame carries the flows to its neighbouring I-frames
            assert ("fwd.X" in ch) == (f < F - 1) and ("bwd.X" in ch) == (f > 0), (f, sorted(ch))
        else:
            assert "fail" in ch
    for f in out["reference_frames"]:  # the kept images are those written
        np.testing.assert_array_equal(metrics.to_png_uint8(out["shown"][f]), frame_png(tmp_path, f))
    name = write_video(tmp_path, F, fps=8)
    import imageio.v2 as iio2

    with iio2.get_reader(tmp_path / name) as rd:
        assert sum(1 for _ in rd) == F
