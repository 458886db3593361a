"""How loading a user's XML scene scales with its shape count, the library body of
``python -m experiments.bench_scene_load [preset=debug] [scene_load.counts=[100,1000]]``.

``write_synthetic_scene`` writes a closed room (six rectangles, x and y in [-1, 1], z from -1 to 4.5
around the cameras) holding N small objects on a grid
above the floor: a mix of PLY boxes (one file each), cubes, spheres and ``instance``s of three
``shapegroup``s of meshes, under four BSDFs (diffuse, rough plastic, rough conductor, principled), one point
light and a boxes sidecar. ``run_scene_load`` times, per N, the stages of ``rrf.scene.load.load_scene``
separately (the fingerprint, Mitsuba's load, the object table, the attribute extraction) and the
whole call, one warm-up then ``scene_load.repeats`` runs (median, min, max), and checks that a
64x64 G-buffer maps every hit to an object. Writes ``results.json``, ``report.md`` and
``scene_load.png`` (log-log seconds against N) into the run directory.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

ROOM_BOXES = {"light_box": [[-0.4, 0.45, -0.4], [0.4, 0.7, 0.4]],
              "camera_box": [[-0.3, -0.2, 2.9], [0.3, 0.3, 3.6]],
              "target_box": [[-0.3, -0.8, -0.3], [0.3, -0.4, 0.3]]}

BSDFS_XML = """    <bsdf type="diffuse" id="matte"><rgb name="reflectance" value="0.6, 0.55, 0.5"/></bsdf>
    <bsdf type="roughplastic" id="plastic"><float name="alpha" value="0.2"/>
        <rgb name="diffuse_reflectance" value="0.3, 0.4, 0.6"/></bsdf>
    <bsdf type="roughconductor" id="metal"><float name="alpha" value="0.15"/></bsdf>
    <bsdf type="principled" id="paint"><rgb name="base_color" value="0.7, 0.2, 0.2"/>
        <float name="roughness" value="0.4"/></bsdf>
"""
BSDF_IDS = ("matte", "plastic", "metal", "paint")

ROOM_XML = """    <shape type="rectangle" id="floor"><transform name="to_world"><scale x="1.01" y="2.8" z="1"/><rotate x="1" angle="-90"/><translate y="-1" z="1.75"/></transform><ref id="matte"/></shape>
    <shape type="rectangle" id="ceiling"><transform name="to_world"><scale x="1.01" y="2.8" z="1"/><rotate x="1" angle="90"/><translate y="1" z="1.75"/></transform><ref id="matte"/></shape>
    <shape type="rectangle" id="back"><transform name="to_world"><scale value="1.01"/><translate z="-1"/></transform><ref id="matte"/></shape>
    <shape type="rectangle" id="front"><transform name="to_world"><scale value="1.01"/><rotate y="1" angle="180"/><translate z="4.5"/></transform><ref id="matte"/></shape>
    <shape type="rectangle" id="left"><transform name="to_world"><scale x="2.8" y="1.01" z="1"/><rotate y="1" angle="90"/><translate x="-1" z="1.75"/></transform><ref id="plastic"/></shape>
    <shape type="rectangle" id="right"><transform name="to_world"><scale x="2.8" y="1.01" z="1"/><rotate y="1" angle="-90"/><translate x="1" z="1.75"/></transform><ref id="plastic"/></shape>
"""

# A unit box [-1, 1]^3 with flat faces: 4 vertices per face with its normal, 2 triangles per face.
_FACES = [((0, 1, 2), 1.0), ((0, 1, 2), -1.0)]


def box_mesh() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions (24, 3), normals (24, 3), triangles (12, 3)) of the box [-1, 1]^3, flat shaded,
    triangles wound counter-clockwise seen from outside."""
    pos, nrm, tri = [], [], []
    for axis in range(3):
        u, v = (axis + 1) % 3, (axis + 2) % 3
        for sign in (1.0, -1.0):
            base = len(pos)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis], p[u], p[v] = sign, a, b
                pos.append(p)
                n = np.zeros(3)
                n[axis] = sign
                nrm.append(n)
            quad = [(0, 1, 2), (0, 2, 3)] if sign > 0 else [(0, 2, 1), (0, 3, 2)]
            tri += [(base + i, base + j, base + k) for i, j, k in quad]
    return np.array(pos), np.array(nrm), np.array(tri, np.int32)


def write_ply(path, positions, triangles, normals=None) -> None:
    """A binary little-endian PLY of float32 vertices (and normals) and int32 triangles."""
    positions = np.asarray(positions, np.float32).reshape(-1, 3)
    triangles = np.asarray(triangles, np.int32).reshape(-1, 3)
    props = "property float x\nproperty float y\nproperty float z\n"
    verts = positions
    if normals is not None:
        props += "property float nx\nproperty float ny\nproperty float nz\n"
        verts = np.concatenate([positions, np.asarray(normals, np.float32).reshape(-1, 3)], axis=1)
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(positions)}\n{props}"
              f"element face {len(triangles)}\nproperty list uchar int vertex_indices\nend_header\n")
    faces = np.zeros(len(triangles), dtype=[("n", "u1"), ("idx", "<i4", (3,))])
    faces["n"], faces["idx"] = 3, triangles
    with open(path, "wb") as fh:
        fh.write(header.encode("ascii"))
        fh.write(np.ascontiguousarray(verts, "<f4").tobytes())
        fh.write(faces.tobytes())


def _grid(n: int) -> tuple[np.ndarray, float]:
    """Centres (n, 3) of n objects on a square grid over the floor in two layers, and their half size."""
    side = int(np.ceil(np.sqrt(n / 2.0)))
    half = 0.8 / side
    ij = np.arange(n)
    layer, k = ij // (side * side), ij % (side * side)
    x = -0.9 + (2 * (k % side) + 1) * 0.9 / side
    z = -0.9 + (2 * (k // side) + 1) * 0.9 / side
    y = -1.0 + half * 0.6 + layer * 0.35
    return np.stack([x, y, z], axis=1), half * 0.6


def _shape_xml(i: int, centre, half: float, mesh_dir: str) -> str:
    """The XML of object i: kind i % 4 (PLY box, cube, sphere, instance), BSDF (i // 4) % 4."""
    cx, cy, cz = (f"{v:.6f}" for v in centre)
    bsdf = f'<ref id="{BSDF_IDS[(i // 4) % 4]}"/>'
    kind = i % 4
    if kind == 0:
        return (f'    <shape type="ply" id="mesh-{i}"><string name="filename" value="{mesh_dir}/box_{i}.ply"/>'
                f'{bsdf}</shape>\n')
    if kind == 1:
        return (f'    <shape type="cube" id="cube-{i}"><transform name="to_world"><scale value="{half:.6f}"/>'
                f'<translate x="{cx}" y="{cy}" z="{cz}"/></transform>{bsdf}</shape>\n')
    if kind == 2:
        return (f'    <shape type="sphere" id="ball-{i}"><point name="center" x="{cx}" y="{cy}" z="{cz}"/>'
                f'<float name="radius" value="{half:.6f}"/>{bsdf}</shape>\n')
    return (f'    <shape type="instance" id="inst-{i}"><ref id="group-{(i // 4) % 3}"/><transform name="to_world">'
            f'<scale value="{half:.6f}"/><rotate y="1" angle="{(i * 37) % 90}"/>'
            f'<translate x="{cx}" y="{cy}" z="{cz}"/></transform></shape>\n')


def _groups_xml(mesh_dir: str) -> str:
    """Three shapegroups of unit-size meshes: a cube, a PLY box shared by every instance of its group,
    a two-shape stack (a flat cube under a small one). No analytic spheres inside groups: Mitsuba
    misses or misplaces hits on a sphere in an instance scaled to a few hundredths."""
    return ('    <shape type="shapegroup" id="group-0"><shape type="cube" id="g0-cube"><ref id="paint"/></shape></shape>\n'
            f'    <shape type="shapegroup" id="group-1"><shape type="ply" id="g1-box"><string name="filename" '
            f'value="{mesh_dir}/group_box.ply"/><ref id="metal"/></shape></shape>\n'
            '    <shape type="shapegroup" id="group-2"><shape type="cube" id="g2-base"><transform name="to_world">'
            '<scale y="0.5"/><translate y="-0.5"/></transform><ref id="matte"/></shape>'
            '<shape type="cube" id="g2-top"><transform name="to_world"><scale value="0.5"/><translate y="0.5"/>'
            '</transform><ref id="plastic"/></shape></shape>\n')


def write_synthetic_scene(folder, n: int) -> str:
    """Write ``folder/scene_N.xml`` (+ ``scene_N.boxes.json``, ``meshes_N/box_I.ply``): a closed room
    with ``n`` small objects (module doc); deterministic. Returns the XML path."""
    folder = Path(folder)
    mesh_dir = f"meshes_{n}"
    (folder / mesh_dir).mkdir(parents=True, exist_ok=True)
    centres, half = _grid(n)
    pos, nrm, tri = box_mesh()
    write_ply(folder / mesh_dir / "group_box.ply", pos, tri, nrm)
    parts = ['<?xml version="1.0" encoding="utf-8"?>\n<scene version="3.0.0">\n', BSDFS_XML, ROOM_XML, _groups_xml(mesh_dir)]
    for i in range(n):
        if i % 4 == 0:
            write_ply(folder / mesh_dir / f"box_{i}.ply", pos * half + centres[i], tri, nrm)
        parts.append(_shape_xml(i, centres[i], half, mesh_dir))
    parts.append('    <emitter type="point" id="light"><point name="position" x="0" y="0.6" z="0"/>'
                 '<rgb name="intensity" value="2, 2, 2"/></emitter>\n</scene>\n')
    path = folder / f"scene_{n}.xml"
    path.write_text("".join(parts), encoding="utf-8")
    (folder / f"scene_{n}.boxes.json").write_text(json.dumps(ROOM_BOXES), encoding="utf-8")
    return str(path)


def expected_object_count(n: int) -> int:
    """Objects ``load_scene`` makes of a synthetic scene: six walls, n objects, one more for each
    instance of the two-shape group (``INSTANCE/SHAPE``)."""
    return 6 + n + sum(1 for i in range(n) if i % 4 == 3 and (i // 4) % 3 == 2)


STAGES = ("fingerprint", "mitsuba_load", "object_table", "attributes", "meshes", "parameters", "total")


def check_section(sl) -> None:
    """One-line errors for a ``scene_load`` section that cannot run."""
    counts = [int(v) for v in sl.counts]
    if not counts or min(counts) < 1:
        raise ValueError(f"scene_load.counts must be a non-empty list of integers >= 1, got {list(sl.counts)}")
    for k in ("repeats", "gbuffer_size"):
        if int(sl[k]) < 1:
            raise ValueError(f"scene_load.{k} must be >= 1, got {sl[k]}")


def timed_load(path: str) -> dict:
    """Seconds of each stage of one ``load_scene`` of XML file ``path`` (``STAGES``; total: the call)."""
    import time

    from rrf.scene.load import load_scene

    stages: dict = {}
    t0 = time.perf_counter()
    load_scene("xml", path, stages=stages)
    stages["total"] = time.perf_counter() - t0
    return stages


def gbuffer_check(path: str, size: int) -> dict:
    """Trace a ``size`` x ``size`` G-buffer of the scene's default view twice: every hit must map to
    an object (the trace raises otherwise). {hits, objects_seen, objects, first_s (the first trace,
    with its kernels' compilation), again_s (the second)}."""
    import time

    from rrf.scene.camera import make_camera
    from rrf.scene.gbuffer import trace_gbuffer
    from rrf.scene.load import load_scene

    scene = load_scene("xml", path)
    d = scene.defaults
    cam = make_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov, size, size)
    seconds = []
    for _ in range(2):
        t0 = time.perf_counter()
        g = trace_gbuffer(scene, cam).gbuffer
        seconds.append(time.perf_counter() - t0)
    oid = np.asarray(g.object_id)
    return {"hits": int((oid >= 0).sum()), "objects_seen": int(len(np.unique(oid[oid >= 0]))),
            "objects": len(scene.object_ids), "first_s": seconds[0], "again_s": seconds[1]}


def measure(folder, counts, repeats: int, gbuffer_size: int, log=print) -> list[dict]:
    """One row per shape count: the scene written under ``folder``, its stage seconds (median, min,
    max of ``repeats`` loads after a warm-up, the counts interleaved round by round) and its G-buffer
    check."""
    import time

    from report.summary import summarize
    from report.timing import interleaved

    paths = {}
    for n in counts:
        t0 = time.perf_counter()
        paths[n] = write_synthetic_scene(folder, int(n))
        log(f"wrote a scene of {n} shapes in {time.perf_counter() - t0:.2f} s")
    runs = interleaved({n: (lambda r, p=paths[n]: timed_load(p)) for n in paths}, repeats)
    rows = []
    for n, loads in runs.items():
        stages = {s: summarize([ld.get(s, 0.0) for ld in loads]) for s in STAGES}
        rows.append({"shapes": int(n), "objects": expected_object_count(int(n)), "seconds": stages,
                     "gbuffer": gbuffer_check(paths[n], gbuffer_size)})
        log(f"N = {n}: load_scene {stages['total']['median']:.3f} s (median of {repeats})")
    return rows


def fits(rows: list[dict]) -> dict:
    """{stage: log-log fit of its median seconds against the shape count}."""
    from report.summary import loglog_fit

    return {s: loglog_fit([r["shapes"] for r in rows], [r["seconds"][s]["median"] for r in rows]) for s in STAGES}


def draw(rows: list[dict], path) -> str:
    """Log-log seconds per stage against the shape count (the PNG's path)."""
    from report.figures import log_axes, pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    x = [r["shapes"] for r in rows]
    for s in STAGES:
        med = [max(r["seconds"][s]["median"], 1e-6) for r in rows]
        lo = [med[k] - max(r["seconds"][s]["min"], 1e-6) for k, r in enumerate(rows)]
        hi = [max(r["seconds"][s]["max"], 1e-6) - med[k] for k, r in enumerate(rows)]
        ax.errorbar(x, med, yerr=[lo, hi], marker="o", lw=2.5 if s == "total" else 1, capsize=2, label=s)
    log_axes(ax)
    ax.set_xlabel("shapes in the XML scene")
    ax.set_ylabel("seconds (median, min-max)")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    return save_figure(fig, path)


def report_markdown(res: dict) -> str:
    """report.md: per shape count the stage medians, the exponents, the G-buffer check, the machine."""
    from report.tables import markdown_table

    rows = []
    for r in res["rows"]:
        sec = r["seconds"]
        rows.append([r["shapes"], r["objects"], *[f"{sec[s]['median']:.3f}" for s in STAGES[:-1]],
                     f"{sec['total']['median']:.3f} ({sec['total']['min']:.3f}-{sec['total']['max']:.3f})",
                     f"{r['gbuffer']['hits']} / {r['gbuffer']['objects_seen']}",
                     f"{r['gbuffer']['first_s']:.2f} / {r['gbuffer']['again_s']:.3f}"])
    expo = ["exponent p (s ~ N^p)", "", *["-" if f["exponent"] is None else f"{f['exponent']:.2f}"
                                         for f in (res["fits"][s] for s in STAGES)], "", ""]
    head = ["shapes", "objects", *STAGES[:-1], "total (min-max)", "G-buffer hits / objects seen",
            "G-buffer s (first / again)"]
    m = res["machine"]
    return "\n".join([
        "# Loading a big XML scene", "",
        f"`{res['command']}`; seconds per stage of `load_scene` (median of {res['repeats']} loads after a warm-up), "
        f"G-buffer {res['gbuffer_size']}x{res['gbuffer_size']}: every hit mapped to an object.", "",
        markdown_table(head, rows + [expo]), "",
        f"Machine: {m['cpu_count']} CPUs, {m['platform']}, Mitsuba {res['backend']}; load average at start "
        f"{', '.join(f'{v:.2f}' for v in m['loadavg_start'])}.", ""])


def run_scene_load(cfg, run_dir: str) -> dict:
    """The benchmark (module doc); writes results.json, report.md and scene_load.png into ``run_dir``."""
    import sys
    import tempfile
    import time

    from frames.atomic import write_atomic, write_json_atomic
    from report.provenance import machine, package_versions, resolved_config
    from rrf.realtime.from_config import init_backend

    sl = cfg.scene_load
    check_section(sl)
    backend = init_backend(cfg).variant
    t_start = time.perf_counter()

    def log(msg):
        print(f"[scene_load {time.perf_counter() - t_start:6.1f} s] {msg}", flush=True)

    res = {"kind": "bench_scene_load", "command": "python -m experiments.bench_scene_load " + " ".join(sys.argv[1:]),
           "backend": backend, "repeats": int(sl.repeats), "gbuffer_size": int(sl.gbuffer_size), "machine": machine(),
           "config": resolved_config(cfg), "versions": package_versions()}
    with tempfile.TemporaryDirectory(prefix="scene_load_") as folder:
        res["rows"] = measure(folder, [int(n) for n in sl.counts], int(sl.repeats), int(sl.gbuffer_size), log)
    res["fits"] = fits(res["rows"])
    res["machine"]["loadavg_end"] = list(os.getloadavg())
    res["runtime_s"] = time.perf_counter() - t_start
    out = Path(run_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "results.json", res)
    write_atomic(out / "report.md", lambda tmp: Path(tmp).write_text(report_markdown(res), encoding="utf-8"))
    try:
        res["files"] = {"figure": draw(res["rows"], out / "scene_load.png")}
    except Exception as exc:  # the figure is a convenience; the JSON is the result
        log(f"figure skipped: {exc}")
    write_json_atomic(out / "results.json", res)
    print(report_markdown(res))
    return res
