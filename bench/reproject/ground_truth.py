"""Ground truth of the reprojection benchmark: frames of a motion from the deterministic RRF renderer.

The renderer (direct light by shadow rays + RRF indirect) has no Monte Carlo noise, so PSNR against
its frames measures reprojection error only. The I-frames at u = 0 and 1 carry their flows
(``rrf.scene.motion.flows_between``); the frames at u = alpha = k / n are the ground truth.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

from bench.reproject.masks import edge_mask
from bench.reproject.motions import flow_stats


class Rendered(NamedTuple):
    """One rendered state: the motion's state, the object poses, linear rgb (float32), the pixel-centre
    G-buffer and the render time (ms)."""
    state: Any
    poses: Any
    rgb: Any
    gbuffer: Any
    ms: float


@dataclass(frozen=True)
class CaseFrames:
    """The frames of one case: the I-frame pair (frames.exr.FrameBuffers with flows), per n the ground
    truth at k = 1..n-1 with its edge mask (``masks.edge_mask``) and object ids, the flow statistics
    (``motions.flow_stats``) and the render times (ms) of every rendered state."""
    prev: Any
    next: Any
    gts: dict
    edges: dict
    object_ids: dict
    flow: dict
    render_ms: list
    supersample: int


def render_states(scene, model, motion, us, pivot, supersample: int = 1) -> list[Rendered]:
    """Frames at normalised times ``us`` from the RRF renderer (deterministic).

    ``supersample`` > 1 renders the colour at that many samples per pixel side (a regular grid over
    the pixel) and box-filters it (an anti-aliased frame); the G-buffer (depth, flows, edge masks)
    stays the pixel-centre one of the frame's own size."""
    from rrf.scene.motion import apply_state, state_at
    from rrf.scene.camera import make_camera
    from rrf.scene.gbuffer import trace_gbuffer
    from rrf.realtime.renderer import render_frame

    ss = max(1, int(supersample))
    out = []
    for u in us:
        st = state_at(motion, float(u), pivot)
        poses = apply_state(scene, st)
        c = st.camera
        if ss == 1:
            fr = render_frame(scene, model, c, st.light[None])
            rgb, g = fr.rgb, fr.gbuffer
        else:
            big = make_camera(c.origin, c.target, c.up, c.fov, c.width * ss, c.height * ss)
            fr = render_frame(scene, model, big, st.light[None])
            rgb = fr.rgb.reshape(c.height, ss, c.width, ss, 3).mean(axis=(1, 3))
            g = trace_gbuffer(scene, c).gbuffer
        out.append(Rendered(st, poses, rgb.astype("float32"), g, fr.times_ms["total"]))
    scene.reset_poses()
    return out


def case_frames(scene, model, motion, ns, pivot, supersample: int = 1) -> CaseFrames:
    """I-frames (with flows) at u = 0, 1 and ground truth at every alpha = k / n for n in ``ns``.

    Renders u = j / L, j = 0..L, L = lcm(ns), once: every k / n is one of them."""
    from frames.exr import FrameBuffers
    from rrf.scene.motion import flows_between

    L = 1
    for n in ns:
        L = L * int(n) // math.gcd(L, int(n))
    r = render_states(scene, model, motion, [j / L for j in range(L + 1)], pivot, supersample)
    a, b = r[0], r[-1]
    fwd, bwd = flows_between(a.gbuffer, a.state, a.poses, b.gbuffer, b.state, b.poses)
    at = lambda n: [r[k * (L // int(n))] for k in range(1, int(n))]  # the frames at alpha = k / n
    return CaseFrames(
        prev=FrameBuffers(a.rgb, a.gbuffer.depth, fwd, None), next=FrameBuffers(b.rgb, b.gbuffer.depth, None, bwd),
        gts={int(n): [x.rgb for x in at(n)] for n in ns}, edges={int(n): [edge_mask(x.gbuffer) for x in at(n)] for n in ns},
        object_ids={int(n): [x.gbuffer.object_id for x in at(n)] for n in ns},
        flow=flow_stats(fwd, a.gbuffer.depth, bwd, b.gbuffer.depth), render_ms=[x.ms for x in r],
        supersample=int(supersample))
