"""Write the held-out study: a cluttered library room in metres, as a user would bring it (Mitsuba
XML, binary PLY meshes, a PNG texture, its boxes sidecar and its movable chair's declaration).

The room is closed, 4 x 2.8 x 5 m, far from the origin (x 2-6, y 0-2.8, z -3-2); its six walls are
slabs 0.1 m thick that overlap at the corners, so every inside corner line lies inside two faces and
no ray slips between them. Six bookcases along three walls hold several hundred books (varied
sizes and colours, thin gaps, leaning books, flat stacks; one mesh per bookcase and colour), a desk
with a lamp, a globe, a mug and papers, four chairs, a sideboard with a copper vase, candlesticks, a
tray and a bowl, two pictures, a rug, and a potted plant of a few hundred thin two-sided leaves. One
point light under the ceiling; its light box keeps 0.2 m from every surface.

No default of the project was tuned on it. Deterministic (one seed, no downloads):
``python tests/data/scenes/study/make_study.py [OUT_DIR] [--small]`` writes OUT_DIR/study.xml
(default ``runs/scenes/study``), ``study.boxes.json``, ``study.movable.json``, ``study.json`` (the
counts), ``meshes/*.ply`` and ``textures/wood.png``. ``--small`` writes a reduced scene for tests.
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import study_geometry as geo  # noqa: E402
from rrf.scene.generated.cache import write_png  # noqa: E402
from rrf.scene.generated.mesh import box, merge, moved, write_ply  # noqa: E402
from rrf.scene.generated.textures import wood  # noqa: E402

ROOM = ((2.0, 0.0, -3.0), (6.0, 2.8, 2.0))  # inside of the room, m
WALL = 0.1  # slab thickness, m
DEFAULT_OUT = "runs/scenes/study"
BOXES = {"light_box": [[2.8, 2.2, -2.0], [5.2, 2.55, 0.5]],
         "camera_box": [[2.7, 1.25, 0.9], [5.0, 1.75, 1.7]],
         "target_box": [[2.6, 0.3, -2.7], [5.4, 1.5, -0.6]],
         "fov_range": [35, 55]}
MOVABLE = {"object": "chair-a", "translation": [[0.0, 0.0, 0.0], [0.0, 0.0, 0.35]], "angle": [0.0, 30.0]}
LIGHT = {"position": (4.0, 2.4, -0.8), "intensity": (10.0, 9.3, 8.2)}  # W/sr
# (id, length along the wall, wall: back (-z), left (-x) or right (+x), start along the wall)
BOOKCASES = (("bookcase-0", 1.05, "back", 2.35), ("bookcase-1", 1.05, "back", 3.45), ("bookcase-2", 1.05, "back", 4.55),
             ("bookcase-3", 0.95, "left", -0.4), ("bookcase-4", 0.95, "left", -1.4), ("bookcase-5", 1.0, "right", -2.55))
BOOK_COLOURS = ((0.45, 0.06, 0.05), (0.07, 0.1, 0.3), (0.08, 0.25, 0.1), (0.6, 0.45, 0.15), (0.75, 0.7, 0.58),
                (0.3, 0.17, 0.08), (0.04, 0.04, 0.04), (0.35, 0.35, 0.37), (0.05, 0.3, 0.32), (0.3, 0.05, 0.12),
                (0.55, 0.25, 0.05), (0.2, 0.12, 0.3), (0.6, 0.6, 0.2), (0.12, 0.2, 0.45), (0.5, 0.15, 0.15),
                (0.15, 0.15, 0.1))
GLOSSY_BOOKS = (1, 6, 9, 13)  # colours with glossy (rough-plastic) covers


@dataclass(frozen=True)
class StudyParams:
    seed: int = 37
    bookcases: int = 6  # the first n of BOOKCASES
    shelves: int = 5
    book_colours: int = 16  # the first n of BOOK_COLOURS: one mesh per bookcase and colour
    stems: int = 12
    leaves: int = 420
    chairs: int = 4
    texture_size: int = 256


SMALL = StudyParams(bookcases=2, shelves=3, book_colours=4, stems=3, leaves=30, chairs=2, texture_size=32)


def _walls() -> dict:
    (x0, y0, z0), (x1, y1, z1) = ROOM
    w = WALL
    return {"floor": box([x0 - w, y0 - w, z0 - w], [x1 + w, y0, z1 + w]),
            "ceiling": box([x0 - w, y1, z0 - w], [x1 + w, y1 + w, z1 + w]),
            "wall-back": box([x0 - w, y0 - w, z0 - w], [x1 + w, y1 + w, z0]),
            "wall-front": box([x0 - w, y0 - w, z1], [x1 + w, y1 + w, z1 + w]),
            "wall-left": box([x0 - w, y0 - w, z0 - w], [x0, y1 + w, z1 + w]),
            "wall-right": box([x1, y0 - w, z0 - w], [x1 + w, y1 + w, z1 + w])}


def _placement(wall: str, start: float) -> tuple:
    """(offset, angle about +y) taking a bookcase's own frame (back at z = 0) onto a wall."""
    (x0, _, z0), (x1, _, _) = ROOM
    gap = 0.005
    return {"back": ((start, 0.0, z0 + gap), 0.0), "left": ((x0 + gap, 0.0, start), np.pi / 2),
            "right": ((x1 - gap, 0.0, start), -np.pi / 2)}[wall]


def _library(p: StudyParams, rng: np.random.Generator) -> tuple[dict, int]:
    """({shape id: (mesh, material)} of the bookcases and their books, book count)."""
    shapes, books = {}, 0
    for cid, length, wall, start in BOOKCASES[: p.bookcases]:
        depth = 0.32
        carcass, levels = geo.bookcase(length, 2.1, depth, p.shelves)
        offset, angle = _placement(wall, start)
        by_colour = [[] for _ in range(p.book_colours)]
        ends = []
        for y, clear in levels:
            row = geo.shelf_books(geo.BOARD, length - geo.BOARD - 0.03, y, clear, depth - 0.03, rng)
            for b in row:
                by_colour[int(rng.integers(p.book_colours))].append(b)
            books += len(row)
            ends.append(box([length - geo.BOARD - 0.025, y, 0.08], [length - geo.BOARD - 0.02, y + 0.14, 0.22]))
        shapes[cid] = (moved(carcass, offset, angle), "oak")
        shapes[f"{cid}-bookends"] = (moved(merge(ends), offset, angle), "steel")
        for k, group in enumerate(by_colour):
            if group:
                shapes[f"{cid}-books-{k}"] = (moved(merge(group), offset, angle), f"book-{k}")
        top = box([0.15, 2.1, 0.05], [0.15 + rng.uniform(0.25, 0.45), 2.1 + rng.uniform(0.08, 0.18), 0.28])
        shapes[f"{cid}-box"] = (moved(top, offset, angle), "cardboard")
    return shapes, books


def _furniture(p: StudyParams, rng: np.random.Generator) -> dict:
    """{shape id: (mesh, material)} of the desk and what stands on it, the chairs, the sideboard and
    its objects, the pictures and the rug."""
    top = 0.76
    wood_mesh, drawers = geo.desk(3.15, 4.65, -1.575, -0.825, top)
    lamp, shade = geo.desk_lamp((4.35, top, -1.45))
    shapes = {"desk": (wood_mesh, "walnut"), "desk-drawers": (drawers, "walnut"),
              "lamp": (lamp, "brass"), "lamp-shade": (shade, "green-enamel"),
              "globe": (geo.sphere((3.45, top + 0.32, -1.35), 0.15), "globe"),
              "globe-stand": (merge([geo.candlestick((3.45, top, -1.35), 0.18)]), "brass"),
              "mug": (geo.bowl((3.95, top, -1.0), 0.04, 0.095), "glaze"),
              "papers": (merge([box([3.7 + 0.02 * k, top, -1.25 + 0.01 * k], [3.91 + 0.02 * k, top + 0.002 * (k + 1), -0.95 + 0.01 * k])
                                for k in range(3)]), "paper"),
              "desk-books": (merge([box([3.2, top + 0.04 * k, -1.1], [3.45 - 0.02 * k, top + 0.04 * (k + 1) - 0.003, -0.9])
                                    for k in range(3)]), "book-0")}
    chairs = [("chair-a", (3.9, 0.008, -0.5), 0.0), ("chair-b", (3.65, 0.008, -2.05), np.pi),
              ("chair-c", (2.8, 0.0, 0.35), 0.9), ("chair-d", (4.95, 0.0, -0.4), -0.6)]
    one = geo.chair(rng)
    for cid, at, angle in chairs[: p.chairs]:
        shapes[cid] = (moved(one, at, angle), "walnut")
    body, doors, handles = geo.sideboard(5.52, 5.98, -1.35, 0.05, 0.82, 3)
    shapes |= {"sideboard": (body, "oak"), "sideboard-doors": (doors, "paint"), "sideboard-handles": (handles, "brass"),
               "vase": (geo.vase((5.75, 0.82, -1.0), 0.34), "copper"),
               "candlesticks": (merge([geo.candlestick((5.75, 0.82, z), 0.24) for z in (-0.12, -1.25)]), "chrome"),
               "tray": (box([5.6, 0.82, -0.62], [5.9, 0.835, -0.3]), "aluminium"),
               "bowl": (geo.bowl((5.75, 0.835, -0.46), 0.1, 0.07), "glaze")}
    for pid, (wall_x, inward, z0, z1, y0, y1) in {"picture-left": (2.0, 1.0, 0.3, 1.2, 1.2, 1.85),
                                                 "picture-right": (6.0, -1.0, -1.2, -0.3, 1.2, 1.75)}.items():
        frame, canvas = geo.picture(wall_x, inward, z0, z1, y0, y1)
        shapes[f"{pid}-frame"] = (frame, "gold")
        shapes[f"{pid}-canvas"] = (canvas, f"canvas-{pid.split('-')[1]}")
    shapes["rug"] = (box([3.0, 0.0, -2.3], [4.8, 0.008, 0.2]), "rug")
    return shapes


def _plant(p: StudyParams, rng: np.random.Generator) -> dict:
    at = (5.05, 0.0, 0.35)
    pot, soil = geo.pot(at, 0.2, 0.38)
    stems, leaves = geo.plant((at[0], 0.35, at[2]), p.stems, p.leaves, rng)
    shapes = {"pot": (pot, "terracotta"), "soil": (soil, "soil"), "stems": (stems, "stem")}
    shapes |= {f"leaves-{k}": (m, "leaf") for k, m in enumerate(leaves)}
    return shapes


def shapes_of(p: StudyParams) -> tuple[dict, dict]:
    """({shape id: (mesh, material)} in file order, counts)."""
    rng = np.random.default_rng(p.seed)
    shapes = {k: (m, "plaster-green" if k == "wall-back" else "plaster") for k, m in _walls().items()}
    shapes["floor"] = (shapes["floor"][0], "floor")
    lib, books = _library(p, rng)
    shapes |= lib | _furniture(p, rng) | _plant(p, rng)
    counts = {"shapes": len(shapes), "triangles": int(sum(m.triangles for m, _ in shapes.values())),
              "books": books, "leaves": p.leaves, "bookcases": p.bookcases}
    return shapes, counts


def _rgb(c) -> str:
    return ", ".join(f"{float(v):.4g}" for v in c)


def _diffuse(c) -> str:
    return f'<bsdf type="diffuse"><rgb name="reflectance" value="{_rgb(c)}"/></bsdf>'


def _rough(kind: str, alpha: float, inner: str) -> str:
    return f'<bsdf type="{kind}"><float name="alpha" value="{alpha}"/>{inner}</bsdf>'


def materials(p: StudyParams) -> dict:
    """{material id: its XML bsdf element} (the id is added when written)."""
    plastic = lambda c, a: _rough("roughplastic", a, f'<rgb name="diffuse_reflectance" value="{_rgb(c)}"/>')  # noqa: E731
    metal = lambda m, a: _rough("roughconductor", a, f'<string name="material" value="{m}"/>')  # noqa: E731
    out = {"plaster": _diffuse((0.72, 0.7, 0.65)), "plaster-green": _diffuse((0.32, 0.42, 0.34)),
           "floor": _rough("roughplastic", 0.2, '<texture type="bitmap" name="diffuse_reflectance">'
                           '<string name="filename" value="textures/wood.png"/>'
                           '<transform name="to_uv"><scale x="5" y="5"/></transform></texture>'),
           "oak": plastic((0.5, 0.34, 0.18), 0.35), "walnut": plastic((0.22, 0.12, 0.06), 0.25),
           "steel": metal("Cr", 0.3), "brass": metal("Au", 0.25), "copper": metal("Cu", 0.18),
           "chrome": metal("Cr", 0.08), "aluminium": metal("Al", 0.2), "gold": metal("Au", 0.35),
           "green-enamel": plastic((0.05, 0.25, 0.1), 0.1), "globe": plastic((0.2, 0.35, 0.55), 0.2),
           "glaze": plastic((0.8, 0.78, 0.72), 0.12), "paint": plastic((0.12, 0.22, 0.2), 0.3),
           "paper": _diffuse((0.85, 0.84, 0.8)), "cardboard": _diffuse((0.5, 0.38, 0.24)),
           "canvas-left": _diffuse((0.6, 0.4, 0.2)), "canvas-right": _diffuse((0.2, 0.35, 0.5)),
           "terracotta": plastic((0.55, 0.25, 0.13), 0.45), "soil": _diffuse((0.12, 0.08, 0.05)),
           "stem": f'<bsdf type="twosided">{_diffuse((0.2, 0.3, 0.1))}</bsdf>',
           "leaf": f'<bsdf type="twosided">{_diffuse((0.1, 0.35, 0.08))}</bsdf>',
           "rug": '<bsdf type="diffuse"><texture type="checkerboard" name="reflectance">'
                  '<rgb name="color0" value="0.5, 0.12, 0.1"/><rgb name="color1" value="0.7, 0.55, 0.3"/>'
                  '<transform name="to_uv"><scale x="8" y="8"/></transform></texture></bsdf>'}
    for k in range(p.book_colours):
        c = BOOK_COLOURS[k]
        out[f"book-{k}"] = plastic(c, 0.3) if k in GLOSSY_BOOKS else _diffuse(c)
    return out


def scene_xml(shapes: dict, p: StudyParams) -> str:
    mats = materials(p)
    used = sorted({m for _, m in shapes.values()}, key=list(mats).index)
    lines = ['<?xml version="1.0" encoding="utf-8"?>',
             "<!-- Written by make_study.py: the held-out study (metres). Boxes: study.boxes.json. -->",
             '<scene version="3.0.0">']
    lines += ["    " + mats[m].replace("<bsdf ", f'<bsdf id="bsdf-{m}" ', 1) for m in used]
    for sid, (_, mat) in shapes.items():
        lines.append(f'    <shape type="ply" id="{sid}"><string name="filename" value="meshes/{sid}.ply"/>'
                     f'<ref id="bsdf-{mat}"/></shape>')
    (lx, ly, lz), inten = LIGHT["position"], LIGHT["intensity"]
    lines += [f'    <emitter type="point" id="lamp-light"><point name="position" x="{lx}" y="{ly}" z="{lz}"/>'
              f'<rgb name="intensity" value="{_rgb(inten)}"/></emitter>', "</scene>", ""]
    return "\n".join(lines)


def write(out_dir, p: StudyParams = StudyParams()) -> dict:
    """Write the scene into ``out_dir``; returns its counts (also written as study.json)."""
    out = Path(out_dir)
    (out / "meshes").mkdir(parents=True, exist_ok=True)
    (out / "textures").mkdir(exist_ok=True)
    shapes, counts = shapes_of(p)
    for sid, (m, _) in shapes.items():
        write_ply(str(out / "meshes" / f"{sid}.ply"), m)
    write_png(out / "textures" / "wood.png", wood(p.seed, p.texture_size, planks=6))
    (out / "study.xml").write_text(scene_xml(shapes, p), encoding="utf-8")
    (out / "study.boxes.json").write_text(json.dumps(BOXES) + "\n", encoding="utf-8")
    (out / "study.movable.json").write_text(json.dumps(MOVABLE) + "\n", encoding="utf-8")
    (out / "study.json").write_text(json.dumps(counts, indent=1) + "\n", encoding="utf-8")
    return counts


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    target = Path(args[0]) if args else Path(DEFAULT_OUT)
    print(json.dumps({"out": str(target / "study.xml"), **write(target, SMALL if "--small" in sys.argv else StudyParams())}))
