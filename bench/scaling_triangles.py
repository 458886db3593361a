"""bench_scaling's ``triangles`` sweep: an RRF frame's stages against the scene's triangle count.

Per count T of ``scaling.triangle_counts`` a scene is written (``write_triangle_scene``): the closed
room of ``bench.scene_load`` (six rectangles, 12 triangles) around one smooth UV sphere of at least T
triangles filling the middle of the view, one point light. Each scene is loaded, a synthetic RRF of
``scaling.leaves`` leaves is made over its bounding box, and its ``scaling.size`` x ``scaling.size``
frame is timed in motion (G-buffer, direct, traversal, rrf, total), the counts interleaved round by
round. The x of a row is the scene's triangle count as Mitsuba holds it.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from bench.scene_load import BSDFS_XML, ROOM_BOXES, ROOM_XML, write_ply

#: Triangles of the room's six rectangles.
ROOM_TRIANGLES = 12
SPHERE_CENTRE = (0.0, -0.45, 0.0)
SPHERE_RADIUS = 0.45


def sphere_mesh(triangles: int, centre=SPHERE_CENTRE, radius: float = SPHERE_RADIUS):
    """(positions, normals, triangles) of a UV sphere of at least ``triangles`` triangles: n rings of
    2n segments, 4 n^2 - 4 n triangles (the poles' rings are fans), outward normals, counter-clockwise
    seen from outside."""
    n = 2
    while 4 * n * n - 4 * n < int(triangles):
        n += 1
    theta = np.linspace(0.0, np.pi, n + 1)[1:-1]  # the n - 1 inner rings
    phi = np.linspace(0.0, 2.0 * np.pi, 2 * n, endpoint=False)
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    ring = np.stack([st * np.cos(phi), np.repeat(ct, 2 * n, axis=1), st * np.sin(phi)], -1)
    nrm = np.concatenate([[[0.0, 1.0, 0.0]], ring.reshape(-1, 3), [[0.0, -1.0, 0.0]]])
    m = 2 * n
    idx = 1 + np.arange((n - 1) * m).reshape(n - 1, m)
    nxt = np.roll(idx, -1, axis=1)
    top = np.stack([np.zeros(m, np.int64), nxt[0], idx[0]], -1)
    bottom_pole = len(nrm) - 1
    bottom = np.stack([np.full(m, bottom_pole), idx[-1], nxt[-1]], -1)
    a, b, c, d = idx[:-1], nxt[:-1], idx[1:], nxt[1:]
    quads = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    tri = np.concatenate([top, quads, bottom]).astype(np.int32)
    return np.asarray(centre) + radius * nrm, nrm, tri


def write_triangle_scene(folder, triangles: int) -> tuple[str, int]:
    """Write ``folder/triangles_T.xml`` (+ its boxes sidecar and ``sphere_T.ply``): the room around
    one sphere of at least ``triangles`` triangles (module doc); deterministic. (XML path, the
    scene's triangles)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    pos, nrm, tri = sphere_mesh(int(triangles))
    write_ply(folder / f"sphere_{triangles}.ply", pos, tri, nrm)
    xml = ('<?xml version="1.0" encoding="utf-8"?>\n<scene version="3.0.0">\n' + BSDFS_XML + ROOM_XML
           + f'    <shape type="ply" id="sphere"><string name="filename" value="sphere_{triangles}.ply"/>'
           '<ref id="plastic"/></shape>\n'
           '    <emitter type="point" id="light"><point name="position" x="0" y="0.6" z="0"/>'
           '<rgb name="intensity" value="2, 2, 2"/></emitter>\n</scene>\n')
    path = folder / f"triangles_{triangles}.xml"
    path.write_text(xml, encoding="utf-8")
    (folder / f"triangles_{triangles}.boxes.json").write_text(json.dumps(ROOM_BOXES), encoding="utf-8")
    return str(path), int(len(tri)) + ROOM_TRIANGLES


def sweep_triangles(folder, sc, repeats: int, log, synthetic_model, frame_tasks, frame_rows) -> list[dict]:
    """The sweep (module doc): rows of the gbuffer, direct, traversal, rrf and total stages per count,
    with x = the scene's triangles. ``synthetic_model``, ``frame_tasks`` and ``frame_rows``: bench.scaling's."""
    from bench.rrf import default_camera
    from report.timing import interleaved
    from rrf.scene.load import load_scene

    S = int(sc.size)
    tasks, extras = {}, {}
    for T in sc.triangle_counts:
        path, tris = write_triangle_scene(folder, int(T))
        scene = load_scene("xml", path)
        model = synthetic_model(*scene.bbox, int(sc.leaves), sc.hidden, sc.attributes)
        light = np.asarray(scene.defaults.light, np.float64)[None]
        tasks.update(frame_tasks(scene, {tris: (model, default_camera(scene, S, S), light)}, repeats))
        extras[tris] = {"x": tris, "triangles": tris, "width": S, "height": S, "num_partitions": model.num_leaves}
        log(f"triangles {tris}: scene written and loaded")
    rows = frame_rows(interleaved(tasks, repeats), extras, ("gbuffer", "direct", "traversal", "rrf", "total"))
    for r in rows:
        if r["series"] == "total":
            log(f"triangles {r['x']}: total {r['ms']['median']:.1f} ms")
    return rows
