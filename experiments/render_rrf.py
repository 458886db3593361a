"""Render one RRF frame: ``python -m experiments.render_rrf run_dir=DIR light=[x,y,z] camera.origin=[..]
camera.target=[..] camera.up=[..] camera.fov=DEG camera.width=W camera.height=H out=FILE.exr``.

Writes R,G,B, direct.*, indirect.*, Z to FILE.exr (with ``next_*``/``prev_*`` keys also the flows
fwd.*/bwd.* that ``interpolate`` reads), a tone-mapped FILE.png, and stage times in ms (medians of
``render.repeats`` renders after a warm-up; min/max beside them) to FILE.exr.json. Several lights:
``lights=[[x,y,z],..] light_colors=[[r,g,b],..]`` (colours relative to the trained light). The scene
is the run's: the record's ``config.scene`` is the scene config the run was trained on.

Flows for ``interpolate``: ``next_camera.origin=.. next_camera.target=..`` (``.up``, ``.fov``),
``next_light=..`` or ``next_pose=[..]`` add fwd.* (the flow to that next frame; unset parts are this
frame's), ``prev_*`` likewise bwd.* (rrf.realtime.neighbours). A light or camera outside the run's
training boxes is rendered all the same, with a warning on stderr and ``extrapolated`` flags in the JSON
(rrf.realtime.extrapolation); a pose outside its declared range is an error.

A scene whose lights are fixed (an XML scene trained without ``scene.light_box``) renders its own
emitters: no ``light=`` (it is refused); an area light takes ``render.direct_spp`` shadow samples
per pixel (``render.penumbra_spp`` more in its penumbrae), an environment ``render.environment_spp``.

A scene with several point lights under its light box (``scene.movable_lights``) renders all of them
at their XML positions and colours; ``light=[x,y,z]`` (one movable light) or ``lights=[[x,y,z],..]``
(one position per movable light, in the file's order) moves the movable ones.
"""
from __future__ import annotations

import hydra

from experiments import config as _schema  # noqa: F401  (registers the structured configs)
from experiments.common import entry, one_line_errors


def run_render(cfg) -> dict:
    import sys

    import jax
    import numpy as np

    from experiments.common import require_output_path
    from frames.atomic import write_json_atomic
    from frames.exr import write_frame
    from report.provenance import package_versions, resolved_config
    from rrf.realtime.extrapolation import extrapolation, scene_boxes, trained_fov_range
    from rrf.realtime.from_config import camera_from_config, init_backend, light_from_config
    from rrf.realtime.neighbours import describe, flow_to, neighbour_from_config
    from rrf.realtime.renderer import blend_of, render_timed, scene_light_set, set_direct_spp
    from rrf.realtime.runs import load_run
    from rrf.scene.frame_channels import split_channels
    from rrf.scene.lights import with_movable_shapes
    from rrf.scene.poses import set_poses

    out = require_output_path(cfg.out)
    if not cfg.run_dir:
        raise ValueError("run_dir=DIR is required")
    info = init_backend(cfg)
    scene, model, meta = load_run(cfg.run_dir)
    set_direct_spp(scene, cfg.render)
    cam = camera_from_config(cfg.camera, scene)
    pose = {str(p.object): ([float(v) for v in p.translation], float(p.angle)) for p in cfg.pose}
    set_poses(scene, pose)  # checked against the run's declared ranges before anything is rendered
    if scene.point_lights:  # several point lights: each at its XML position and colour, the movable ones moved
        lights, colors = scene_light_set(scene, cfg.light, cfg.lights, cfg.light_colors)
    elif cfg.lights is not None:
        lights = np.asarray(cfg.lights, np.float64).reshape(-1, 3)
        colors = None if cfg.light_colors is None else np.asarray(cfg.light_colors, np.float64).reshape(-1, 3)
    else:
        lights, colors = light_from_config(cfg.light, scene)[None], None
    near = {k: neighbour_from_config(k, cfg[f"{k}_camera"], cfg[f"{k}_light"], cfg[f"{k}_pose"], scene, cam, lights, pose)
            for k in ("next", "prev")}  # checked before anything is rendered
    ranges = {oid: (r.translation, r.angle) for oid, r in scene.movable.items()} if scene.movable else {}
    fov_range = trained_fov_range(scene, meta)
    flags, warnings = extrapolation(scene_boxes(scene), lights, cam.origin, cam.target, pose, ranges, cam.fov, fov_range)
    frame, stats = render_timed(scene, model, cam, lights, colors, repeats=int(cfg.render.repeats),
                                blend=blend_of(cfg.render))
    fwd, bwd = (None if near[k] is None else flow_to(scene, frame.gbuffer, cam, near[k]) for k in ("next", "prev"))
    write_frame(out, split_channels(frame.direct, frame.indirect, frame.gbuffer.depth, fwd, bwd))
    record = {s: stats[s]["median"] for s in stats}
    record.update({
        "stats_ms": stats, "repeats": int(cfg.render.repeats), "width": cam.width, "height": cam.height,
        "num_lights": int(len(lights)), "num_partitions": int(model.num_leaves), "model_bytes": int(model.model_bytes),
        "attributes": [n for n, _ in model.attributes], "poses": {k: {"translation": t, "angle": a} for k, (t, a) in pose.items()},
        "backend": info.variant, "jax_backend": jax.default_backend(),
        "versions": package_versions(),
        "config": {**resolved_config(cfg), "scene": dict(meta.get("scene_config") or {"name": scene.name})},
        "extrapolated": flags,
        "lights": [lt.describe() for lt in with_movable_shapes(scene.lights, scene.movable)], "direct_spp": int(scene.direct_spp),
        "penumbra_spp": int(scene.penumbra_spp), "environment_spp": int(scene.environment_spp),
        "portals": [p.describe() for p in scene.portals], **{k: describe(v) for k, v in near.items() if v is not None},
    })
    write_json_atomic(str(out) + ".json", record)
    for line in warnings:
        print(f"warning: {line}", file=sys.stderr)
    if cfg.png:  # the preview FILE.png, last: after the frame and its record
        from frames.preview import write_preview

        write_preview(out, frame.rgb)
    print(f"wrote {out}: total {record['total']:.1f} ms (gbuffer {record['gbuffer']:.1f}, direct {record['direct']:.1f}, "
          f"traversal {record['traversal']:.1f}, rrf {record['rrf']:.1f})")
    return record


@hydra.main(config_path="../configs", config_name="render_rrf", version_base=None)
@one_line_errors
def main(cfg) -> None:
    run_render(cfg)


if __name__ == "__main__":
    entry(main, "render_rrf")
