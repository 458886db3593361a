"""Path-traced reference frame: ``python -m experiments.reference scene=NAME light=[..] camera.origin=[..]
camera.target=[..] camera.up=[..] camera.fov=DEG camera.width=W camera.height=H spp=N out=FILE.exr``.

Writes a frame file with R,G,B, direct.*, indirect.*, Z, ``FILE.exr.json`` (seconds, spp, config,
backend, package versions) and, unless ``png=false``, its tone-mapped preview ``FILE.png``
(``frames.preview``).
"""
from __future__ import annotations

import hydra

from experiments import config as _schema  # noqa: F401  (registers the structured config)
from experiments.common import entry, one_line_errors


def run_reference(cfg) -> dict:
    """Render the reference described by ``cfg`` into ``cfg.out``; returns the run record."""
    from experiments.common import require_output_path
    from frames.atomic import write_json_atomic
    from frames.exr import RGB, stack, write_frame
    from frames.preview import write_preview
    from report.progress import progress
    from report.provenance import package_versions, resolved_config
    from rrf.realtime.from_config import camera_from_config, init_backend, light_from_config, load_scene_from_config
    from rrf.scene.frame_channels import reference_channels
    from rrf.scene.gbuffer import render_gbuffer
    from rrf.scene.reference import render_reference

    out = require_output_path(cfg.out)
    if cfg.spp < 1:
        raise ValueError(f"spp must be >= 1, got {cfg.spp}")
    info = init_backend(cfg)
    scene = load_scene_from_config(cfg.scene)
    cam = camera_from_config(cfg.camera, scene)
    scene.set_light(light_from_config(cfg.light, scene))
    g, _ = render_gbuffer(scene, cam, with_direct=False)
    with progress(cfg.spp, "reference", "spp", enabled=bool(cfg.progress)) as bar:
        ref = render_reference(scene, cam, cfg.spp, cfg.seed, progress=bar.update)
    channels = reference_channels(ref, g.depth)
    write_frame(out, channels)
    record = {
        "seconds": ref.seconds,
        "spp": ref.spp,
        "width": cam.width,
        "height": cam.height,
        "backend": info.variant,
        "versions": package_versions(),
        "config": resolved_config(cfg),
    }
    write_json_atomic(str(out) + ".json", record)
    if cfg.png:  # last, after the frame and its record: nothing that can fail follows it
        write_preview(out, stack(channels, RGB))
    print(f"wrote {out} ({cam.width}x{cam.height}, {cfg.spp} spp, {ref.seconds:.2f} s, {info.variant})")
    return record


@hydra.main(config_path="../configs", config_name="reference", version_base=None)
@one_line_errors
def main(cfg) -> None:
    run_reference(cfg)


if __name__ == "__main__":
    entry(main, "reference")
