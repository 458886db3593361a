"""Leak count of the built-in rooms: rays that slip between two walls, open seams against closed.

``python -m bench.room_leaks [--random 200] [--size 256] [--large 4] [--aimed 1000] [--pt 50]``
prints one markdown table (and writes it with a JSON beside it under ``--out``): per scene and wall
geometry (``rectangles``: Mitsuba's rectangles meeting edge to edge, seams open; ``closed``: the
library's rooms, rrf.scene.library._closed_room) the leaking pixels of

- random cameras in the camera box (fov 0.7-1.3x the scene's) at ``--size`` and at 1024x1024;
- cameras aimed at seam points (33x33, the centre ray through the seam: rrf.scene.leaks.seam_cameras);
- the path tracer's black pixels (256 spp, every bounce) of ``--pt`` of those aimed cameras: in-room
  pixels whose radiance is exactly 0.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from types import SimpleNamespace

from report.tables import markdown_table


def _black_pixels(scene, cams, spp: int = 256) -> int:
    from rrf.scene.camera import primary_rays
    from rrf.scene.leaks import rays_inside_room
    from rrf.scene.reference import trace_paths

    black = 0
    for k, cam in enumerate(cams):
        o, d = primary_rays(cam)
        L = trace_paths(scene, o, d, spp, seed=k, max_depth=-1)
        black += int((rays_inside_room(o, d) & (L.max(axis=1) <= 0.0)).sum())
    return black


def measure(scenes, random: int, size: int, large: int, aimed: int, pt: int, seed: int = 0) -> list[dict]:
    from rrf.scene.backend import init_mitsuba, mitsuba_module
    from rrf.scene.leaks import count_leaks, random_cameras, seam_cameras
    from rrf.scene.library import BUILDERS
    from rrf.scene.load import load_scene

    init_mitsuba()
    mi = mitsuba_module()
    rows = []
    for name in scenes:
        closed = load_scene(name)
        cams = {
            f"random {size}": random_cameras(closed, random, size, size, seed),
            "random 1024": random_cameras(closed, large, 1024, 1024, seed + 1),
            "aimed 33": seam_cameras(closed, aimed, 33, seed + 2),
        }
        geoms = {"rectangles": SimpleNamespace(mi_scene=mi.load_dict(BUILDERS[name](mi, closed=False)[0], optimize=False)),
                 "closed": closed}
        for geom, sc in geoms.items():
            t0 = time.perf_counter()
            row = {"scene": name, "geometry": geom}
            for label, cs in cams.items():
                r = count_leaks(sc, cs)
                row[label] = {"cameras": len(cs), "leaks": r["leaks"], "cameras_leaking": r["cameras_leaking"],
                              "inside_pixels": r["inside_pixels"]}
            row["pt black (aimed 33, 256 spp)"] = {"cameras": pt, "leaks": _black_pixels(sc, cams["aimed 33"][:pt])}
            row["seconds"] = time.perf_counter() - t0
            rows.append(row)
            print(json.dumps(row), flush=True)
    return rows


def table(rows: list[dict]) -> str:
    keys = [k for k in rows[0] if isinstance(rows[0][k], dict)]
    head = ["scene", "geometry"] + [f"{k} ({rows[0][k]['cameras']} cams)" for k in keys]
    body = [[r["scene"], r["geometry"]] + [f"{r[k]['leaks']}" + (f" px in {r[k]['cameras_leaking']} cams"
                                                                   if "cameras_leaking" in r[k] else " px") for k in keys]
            for r in rows]
    return markdown_table(head, body)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=["cornell_box", "cornell_glossy", "textured_room"])
    ap.add_argument("--random", type=int, default=200)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--large", type=int, default=4)
    ap.add_argument("--aimed", type=int, default=1000)
    ap.add_argument("--pt", type=int, default=50)
    ap.add_argument("--out", default="runs/room_leaks")
    a = ap.parse_args(argv)
    rows = measure(a.scenes, a.random, a.size, a.large, a.aimed, a.pt)
    md = table(rows)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "leaks.json").write_text(json.dumps(rows, indent=1))
    (out / "leaks.md").write_text(md + "\n")
    print(md)


if __name__ == "__main__":
    main()
