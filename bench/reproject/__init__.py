"""Benchmark of B-frame reprojection against frames rendered at t + alpha, the library body of
``python -m experiments.bench_reproject``.

The RRF renderer renders the I-frames at t and t + 1 and the ground truth at every t + alpha
(alpha = k / n) with the camera, the movable object and the light at their interpolated poses
(``rrf.scene.motion.state_at``, u = alpha over one I-frame interval). The model comes from the
command's config (the model cache); its accuracy does not matter here because I-frames and ground
truth share the renderer.

- ``motions``: the scenario motions (camera, object, both; light) and their calibration to a screen speed;
- ``ground_truth``: the frames of a motion (I-frames with flows, ground truth, edge masks);
- ``masks``, ``metrics``: edge and border masks, per-B-frame metrics and diagnostics;
- ``evaluation``: search settings, the methods and their rows for one case;
- ``scenarios`` (the cases and the initialisation ablation), ``glossy`` (the moving-light
  limitation), ``timing`` (B-frame against an RRF I-frame, a path-traced reference and its memory floor);
- ``report`` (summaries, targets, summary.md), ``plots`` (figures); ``run`` (the run and its files);
- ``trade``: time per displayed frame against error over runs (``experiments.gather``'s B-frame trade).
"""
from bench.reproject.run import run_bench

__all__ = ["run_bench"]
