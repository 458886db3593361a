"""A B-frame's re-render stage times in its metrics.json record (sequence.run.fallback_stages), read from
the fallback's own per-frame records."""
from sequence.run import fallback_stages


def test_stages_of_the_frame_with_its_alpha():
    calls = [{"alpha": 0.25, "pixels": 10, "frames_in_call": 2,
              "stages_ms": {"gbuffer": 1.0, "direct": 0.5, "inputs": 0.2, "trace_ms": 2.0, "shared_rrf_ms": 3.0,
                            "batch_rrf": 6.0}},
             {"alpha": 0.75, "pixels": 30, "frames_in_call": 2,
              "stages_ms": {"move_ms": 0.5, "subset_ms": 6.0, "gbuffer": 4.0, "direct": 1.5, "inputs": 0.4, "trace_ms": 6.5,
                            "shared_rrf_ms": 3.0}}]
    assert fallback_stages(calls, 0.75) == {"pixels": 30, "move_ms": 0.5, "subset_ms": 6.0, "gbuffer": 4.0, "direct": 1.5,
                                            "inputs": 0.4, "trace_ms": 6.5, "shared_rrf_ms": 3.0}
    assert fallback_stages(calls, 0.25)["pixels"] == 10 and "batch_rrf" not in fallback_stages(calls, 0.25)
    assert fallback_stages(calls, 0.5) == {}  # nothing re-rendered in that frame


def test_stages_of_a_frame_traced_in_the_intervals_one_launch():
    calls = [{"alpha": 0.5, "pixels": 12, "frames_in_call": 3,
              "stages_ms": {"launch_ms": 1.5, "inputs": 0.2, "frames_in_launch": 3, "trace_ms": 1.8, "shared_rrf_ms": 2.0,
                            "batch_rrf": 6.0}}]
    got = fallback_stages(calls, 0.5)
    assert got == {"pixels": 12, "launch_ms": 1.5, "inputs": 0.2, "trace_ms": 1.8, "shared_rrf_ms": 2.0, "frames_in_launch": 3}
    assert isinstance(got["frames_in_launch"], int) and "move_ms" not in got
