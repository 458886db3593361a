"""How loading a user's XML scene scales with its shape count, the library body of
``python -m experiments.bench_scene_load [preset=debug] [scene_load.counts=[100,1000]]``.

``write_synthetic_scene`` writes a closed room (six rectangles) holding N small objects on a grid
above the floor: a mix of PLY boxes (one file each), cubes, spheres and ``instance``s of three
``shapegroup``s, under four BSDFs (diffuse, rough plastic, rough conductor, principled), one point
light and a boxes sidecar. ``run_scene_load`` times, per N, the stages of ``rrf.scene.load.load_scene``
separately (the fingerprint, Mitsuba's load, the object table, the attribute extraction) and the
whole call, one warm-up then ``scene_load.repeats`` runs (median, min, max), and checks that a
64x64 G-buffer maps every hit to an object. Writes ``results.json``, ``report.md`` and
``scene_load.png`` (log-log seconds against N) into the run directory.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

ROOM_BOXES = {"light_box": [[-0.4, 0.45, -0.4], [0.4, 0.7, 0.4]],
              "camera_box": [[-0.3, -0.2, 2.9], [0.3, 0.3, 3.6]],
              "target_box": [[-0.3, -0.8, -0.3], [0.3, -0.4, 0.3]]}

_BSDFS = """    <bsdf type="diffuse" id="matte"><rgb name="reflectance" value="0.6, 0.55, 0.5"/></bsdf>
    <bsdf type="roughplastic" id="plastic"><float name="alpha" value="0.2"/>
        <rgb name="diffuse_reflectance" value="0.3, 0.4, 0.6"/></bsdf>
    <bsdf type="roughconductor" id="metal"><float name="alpha" value="0.15"/></bsdf>
    <bsdf type="principled" id="paint"><rgb name="base_color" value="0.7, 0.2, 0.2"/>
        <float name="roughness" value="0.4"/></bsdf>
"""
BSDF_IDS = ("matte", "plastic", "metal", "paint")

_ROOM = """    <shape type="rectangle" id="floor"><transform name="to_world"><scale value="1.01"/><rotate x="1" angle="-90"/><translate y="-1"/></transform><ref id="matte"/></shape>
    <shape type="rectangle" id="ceiling"><transform name="to_world"><scale value="1.01"/><rotate x="1" angle="90"/><translate y="1"/></transform><ref id="matte"/></shape>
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


def _groups_xml() -> str:
    """Three shapegroups of unit-size shapes (a cube, a sphere, a cube and a small sphere)."""
    return ('    <shape type="shapegroup" id="group-0"><shape type="cube" id="g0-cube"><ref id="paint"/></shape></shape>\n'
            '    <shape type="shapegroup" id="group-1"><shape type="sphere" id="g1-ball"><ref id="metal"/></shape></shape>\n'
            '    <shape type="shapegroup" id="group-2"><shape type="cube" id="g2-base"><transform name="to_world">'
            '<scale y="0.5"/><translate y="-0.5"/></transform><ref id="matte"/></shape>'
            '<shape type="sphere" id="g2-top"><transform name="to_world"><scale value="0.5"/><translate y="0.5"/>'
            '</transform><ref id="plastic"/></shape></shape>\n')


def write_synthetic_scene(folder, n: int) -> str:
    """Write ``folder/scene_N.xml`` (+ ``scene_N.boxes.json``, ``meshes_N/box_I.ply``): a closed room
    with ``n`` small objects (module doc); deterministic. Returns the XML path."""
    folder = Path(folder)
    mesh_dir = f"meshes_{n}"
    (folder / mesh_dir).mkdir(parents=True, exist_ok=True)
    centres, half = _grid(n)
    pos, nrm, tri = box_mesh()
    parts = ['<?xml version="1.0" encoding="utf-8"?>\n<scene version="3.0.0">\n', _BSDFS, _ROOM, _groups_xml()]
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
