"""``plant``: a potted plant of many thin two-sided leaves on a table in a closed room.

The room is the built-in [-1, 1]^3 room open at +z (rrf.scene.library), closed from inside. On a
wooden table stand a terracotta pot with soil, ``stems`` curved stems and ``leaves`` small leaves
(each a curved, folded 5 x 3 vertex grid, two-sided diffuse; one mesh of leaves per stem), and a book
that is the scene's movable object. The geometry follows from ``PlantParams`` and its fixed seed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rrf.scene.generated import cache, mesh, textures
from rrf.scene.generated.mesh import Mesh, box, lathe, merge, tube
from rrf.scene.rooms import SceneDefaults

LEAF_ROWS, LEAF_COLS = 5, 3  # vertices along and across a leaf


@dataclass(frozen=True)
class PlantParams:
    seed: int = 35
    stems: int = 10
    leaves: int = 640  # in all, spread evenly over the stems
    stem_length: tuple = (0.3, 0.5)  # world units
    leaf_length: tuple = (0.05, 0.085)
    leaf_width: float = 0.4  # width / length
    pot_centre: tuple = (0.0, -0.45, -0.2)  # the pot's bottom centre, on the table top
    texture_size: int = 256


def _stem_curves(p: PlantParams, rng: np.random.Generator) -> list:
    """Per stem a polyline (16, 3): a quadratic Bezier from the soil, leaning outward."""
    top = np.asarray(p.pot_centre) + [0.0, 0.17, 0.0]
    curves = []
    for s in range(p.stems):
        yaw = 2 * np.pi * s / p.stems + rng.uniform(-0.3, 0.3)
        tilt = rng.uniform(0.2, 0.85)
        length = rng.uniform(*p.stem_length)
        base = top + rng.uniform(0.0, 0.05) * np.array([np.cos(yaw), 0.0, np.sin(yaw)])
        lean = np.array([np.sin(tilt) * np.cos(yaw), np.cos(tilt), np.sin(tilt) * np.sin(yaw)])
        ctrl = base + [0.0, 0.5 * length, 0.0]
        end = base + length * lean
        t = np.linspace(0.0, 1.0, 16)[:, None]
        curves.append((1 - t) ** 2 * base + 2 * t * (1 - t) * ctrl + t**2 * end)
    return curves


def _leaves_on(curve: np.ndarray, count: int, p: PlantParams, rng: np.random.Generator) -> Mesh:
    """``count`` leaves along the upper three quarters of a stem, each pointing away from it at a
    random yaw and elevation, bent down along its length and folded along its midrib."""
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))]
    at = np.sort(rng.uniform(0.25, 1.0, count)) * arc[-1]
    base = np.stack([np.interp(at, arc, curve[:, k]) for k in range(3)], -1)
    yaw = rng.uniform(0, 2 * np.pi, count)
    elev = rng.uniform(-0.35, 0.6, count)
    length = rng.uniform(*p.leaf_length, count)
    axis = np.stack([np.cos(elev) * np.cos(yaw), np.sin(elev), np.cos(elev) * np.sin(yaw)], -1)
    side = np.cross(axis, [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    normal = np.cross(side, axis)
    u = np.linspace(0.0, 1.0, LEAF_ROWS)[:, None]
    v = np.linspace(-1.0, 1.0, LEAF_COLS)[None, :]
    half = 0.5 * p.leaf_width * np.sin(np.pi * (0.06 + 0.88 * u)) ** 0.7  # never zero: no degenerate triangles
    bend = rng.uniform(0.1, 0.35, count)
    L = length[:, None, None, None]
    pts = (base[:, None, None] + 0.01 * axis[:, None, None]
           + L * u[None, :, :, None] * axis[:, None, None]
           + L * (v * half)[None, :, :, None] * side[:, None, None]
           + L * (0.25 * np.abs(v) * half - bend[:, None, None] * u**2)[..., None] * normal[:, None, None])
    grid = mesh._grid_faces(LEAF_ROWS, LEAF_COLS, wrap=False)
    faces = grid[None] + (LEAF_ROWS * LEAF_COLS * np.arange(count))[:, None, None]
    return Mesh(pts.reshape(-1, 3), faces.reshape(-1, 3))


def _pot(c) -> tuple[Mesh, Mesh]:
    """(pot, soil): a tapered terracotta pot 0.2 high with a rim, and the soil disk inside it."""
    pot = lathe([[[0.09, 0.0], [0.13, 0.2]], [[0.13, 0.2], [0.115, 0.2]], [[0.115, 0.2], [0.105, 0.17]],
                 [[0.0, 0.0], [0.09, 0.0]]], 48)
    soil = lathe([[[0.105, 0.17], [0.0, 0.17]]], 48)
    return mesh.moved(pot, c), mesh.moved(soil, c)


def _table() -> Mesh:
    legs = [box([x - 0.02, -1.0, z - 0.02], [x + 0.02, -0.49, z + 0.02]) for x in (-0.41, 0.41) for z in (-0.56, 0.16)]
    return merge([box([-0.45, -0.49, -0.6], [0.45, -0.45, 0.2])] + legs)


DEFAULTS = SceneDefaults(
    light_box=[[-0.7, 0.55, -0.7], [0.7, 0.78, 0.6]],
    camera_box=[[-0.5, -0.2, 2.8], [0.5, 0.4, 3.8]],
    target_box=[[-0.25, -0.45, -0.4], [0.25, 0.05, 0.0]],
    light=[0.0, 0.65, -0.1],
    light_intensity=[2.5, 2.4, 2.2],
    camera_origin=[0.0, 0.05, 3.5],
    camera_target=[0.0, -0.2, -0.2],
    camera_fov=40.0,
    movable=("book",),
    # the book slides toward the table's front edge and turns; it stays on the table and clear of the pot
    movable_ranges={"book": {"translation": [[0.0, 0.0, 0.0], [0.0, 0.0, 0.08]], "angle": [0.0, 40.0]}},
)

BOOK = ([0.2, -0.45, -0.05], [0.34, -0.41, 0.06])  # the movable book's rest box on the table


def generate(p: PlantParams) -> tuple[dict, dict, dict]:
    """(meshes, textures, counts) of the plant scene (cache.scene_folder's ``make_files``)."""
    rng = np.random.default_rng(p.seed)
    curves = _stem_curves(p, rng)
    per = np.full(p.stems, p.leaves // p.stems)
    per[: p.leaves % p.stems] += 1
    meshes = {f"leaves-{s}.ply": _leaves_on(c, int(n), p, rng) for s, (c, n) in enumerate(zip(curves, per))}
    meshes["stems.ply"] = merge([tube(c, np.linspace(0.006, 0.003, len(c)), 6) for c in curves])
    meshes["pot.ply"], meshes["soil.ply"] = _pot(p.pot_centre)
    meshes["table.ply"] = _table()
    meshes["book.ply"] = box(*BOOK)
    tex = {"wood.png": textures.wood(p.seed, p.texture_size),
           "floor.png": textures.wood(p.seed + 1, p.texture_size, (0.6, 0.5, 0.38), (0.4, 0.3, 0.2), planks=6)}
    counts = {"leaves": int(p.leaves), "triangles": int(sum(m.triangles for m in meshes.values()))}
    return meshes, tex, counts


def _diffuse(rgb) -> dict:
    return {"type": "diffuse", "reflectance": {"type": "rgb", "value": list(rgb)}}


def scene_dict(mi, folder, p: PlantParams, rgb) -> dict:
    """The Mitsuba dict of the plant scene (walls as rectangles, before they are closed)."""
    T = mi.ScalarTransform4f
    ply = lambda f, b: cache.mesh_shape(folder, f, b)  # noqa: E731
    bitmap = lambda f, scale=1.0: {"type": "bitmap", "filename": str(folder / f), "to_uv": T().scale([scale, scale, 1])}  # noqa: E731
    d = {
        "type": "scene",
        "floor": {"type": "rectangle", "to_world": T().translate([0, -1, 0]).rotate([1, 0, 0], -90),
                  "bsdf": {"type": "diffuse", "reflectance": bitmap("floor.png", 2.0)}},
        "ceiling": {"type": "rectangle", "to_world": T().translate([0, 1, 0]).rotate([1, 0, 0], 90), "bsdf": _diffuse([0.8, 0.8, 0.78])},
        "back": {"type": "rectangle", "to_world": T().translate([0, 0, -1]), "bsdf": _diffuse([0.75, 0.72, 0.62])},
        "left-wall": {"type": "rectangle", "to_world": T().translate([-1, 0, 0]).rotate([0, 1, 0], 90), "bsdf": _diffuse([0.55, 0.62, 0.7])},
        "right-wall": {"type": "rectangle", "to_world": T().translate([1, 0, 0]).rotate([0, 1, 0], -90), "bsdf": _diffuse([0.72, 0.6, 0.5])},
        "table": ply("table.ply", {"type": "roughplastic", "alpha": 0.25, "diffuse_reflectance": bitmap("wood.png")}),
        "pot": ply("pot.ply", {"type": "roughplastic", "alpha": 0.35, "diffuse_reflectance": rgb([0.62, 0.3, 0.18])}),
        "soil": ply("soil.ply", _diffuse([0.12, 0.08, 0.05])),
        "stems": ply("stems.ply", {"type": "twosided", "bsdf": _diffuse([0.25, 0.35, 0.12])}),
        "book": ply("book.ply", {"type": "roughplastic", "alpha": 0.3, "diffuse_reflectance": rgb([0.2, 0.3, 0.55])}),
    }
    shades = np.random.default_rng(p.seed + 2).uniform(0.8, 1.15, p.stems)
    for s in range(p.stems):
        green = np.clip(np.array([0.12, 0.4, 0.08]) * shades[s], 0.0, 1.0).tolist()
        d[f"leaves-{s}"] = ply(f"leaves-{s}.ply", {"type": "twosided", "bsdf": _diffuse(green)})
    return d
