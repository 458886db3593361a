"""``kitchen``: a furnished kitchen in a closed room, repeated furniture as copies and instances.

The room is the built-in [-1, 1]^3 room open at +z (rrf.scene.library), closed from inside, with a
tiled floor. Along the back wall stand base and wall cabinets with their doors and handles, a marble
counter with a stove, a copper pot, a kettle, bottles, canisters and a toaster (the movable object);
on the left a fridge and a picture, on the right shelves of jars and cans; in the middle a table with
plates, mugs and a bowl of fruit, four chairs and a rug. Repeated parts are a ``shapegroup`` each:
the chairs are ``instance``s of theirs, the others meshes of their own that read the group's files
(``KitchenParams.instanced``). Textures are generated (wood, tiles, marble) or procedural (the rug's
checkerboard); glossy parts are rough plastic and rough conductors. Lathed objects carry most of the
triangles.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rrf.scene.generated import cache, textures
from rrf.scene.generated.mesh import Mesh, box, lathe, merge, moved
from rrf.scene.rooms import SceneDefaults


@dataclass(frozen=True)
class KitchenParams:
    seed: int = 35
    units: int = 6  # base and wall cabinets along the back wall
    jars_per_shelf: int = 8
    cans_per_shelf: int = 4
    fruits: int = 10
    segments: int = 128  # around a bottle, the pot and the kettle (smaller objects use half)
    # groups placed by Mitsuba ``instance``s; the other groups' copies are meshes of their own (the
    # group's files with a ``to_world``). On the LLVM backend each instance adds milliseconds to every
    # G-buffer and path-tracing call (the doors' 12 add 90 ms to a 64x48 G-buffer of 65 ms), a mesh a
    # fraction of that
    instanced: tuple = ("chair",)
    texture_size: int = 256


DEFAULTS = SceneDefaults(
    light_box=[[-0.4, 0.1, -0.45], [0.5, 0.78, 0.6]],
    camera_box=[[-0.5, -0.2, 2.8], [0.5, 0.4, 3.8]],
    target_box=[[-0.3, -0.5, -0.5], [0.3, 0.0, 0.0]],
    light=[0.05, 0.55, 0.0],
    light_intensity=[3.0, 2.85, 2.6],
    camera_origin=[0.0, 0.1, 3.4],
    camera_target=[0.0, -0.3, -0.3],
    camera_fov=45.0,
    movable=("toaster",),
    # the toaster slides right along the counter and turns, clear of the canisters behind it
    movable_ranges={"toaster": {"translation": [[0.0, 0.0, 0.0], [0.12, 0.0, 0.0]], "angle": [0.0, 30.0]}},
)


def _profile(radius, y0: float, y1: float, n: int) -> np.ndarray:
    """(n, 2) (radius, y) points of a wall from y0 to y1, ``radius(t)`` for t in [0, 1]."""
    t = np.linspace(0.0, 1.0, n)
    return np.stack([radius(t), y0 + (y1 - y0) * t], -1)


def _closed_lathe(radius, height: float, n: int, segments: int) -> Mesh:
    """A solid of revolution from y = 0 to ``height``: bottom disk, wall, top disk."""
    wall = _profile(radius, 0.0, height, n)
    r0, r1 = float(wall[0, 0]), float(wall[-1, 0])
    return lathe([[[0.0, 0.0], [r0, 0.0]], wall, [[r1, height], [0.0, height]]], segments)


def _bottle(k: int, segments: int) -> Mesh:
    body, neck, h = 0.03 + 0.004 * (k % 3), 0.011 + 0.002 * (k % 2), 0.2 + 0.02 * (k % 4)
    shoulder = 0.55 + 0.05 * (k % 3)
    r = lambda t: np.where(t < shoulder, body, neck + (body - neck) * 0.5 * (1 + np.cos(np.pi * np.clip((t - shoulder) / 0.25, 0, 1))))  # noqa: E731
    return _closed_lathe(r, h, 60, segments)


def _vessel(radius, height: float, wall: float, n: int, segments: int) -> Mesh:
    """An open vessel (pot, mug, bowl, plate): outer wall, rim, inner wall, inner floor, bottom."""
    outer = _profile(radius, 0.0, height, n)
    inner = _profile(lambda t: radius(1.0 - t) - wall, height, wall, n)  # drawn downward: faces the axis
    return lathe([[[0.0, 0.0], [outer[0, 0], 0.0]], outer, [[outer[-1, 0], height], [inner[0, 0], height]],
                  inner, [[inner[-1, 0], wall], [0.0, wall]]], segments)


def _chair() -> dict:
    """The chair group's meshes (local: seat centre above the origin, back toward -x)."""
    legs = [box([x - 0.012, 0.0, z - 0.012], [x + 0.012, 0.42, z + 0.012]) for x in (-0.09, 0.09) for z in (-0.09, 0.09)]
    back = [box([-0.102, 0.42, z - 0.012], [-0.078, 0.85, z + 0.012]) for z in (-0.09, 0.09)]
    slat = box([-0.1, 0.68, -0.09], [-0.08, 0.8, 0.09])
    return {"frame": merge(legs + back + [slat]), "seat": box([-0.1, 0.42, -0.1], [0.1, 0.45, 0.1])}


def _groups(p: KitchenParams) -> dict:
    """Per shapegroup its shapes: {group: {shape: (Mesh, material)}} in local coordinates."""
    w = 1.96 / p.units
    half = p.segments // 2
    apple = lambda t: 0.025 * np.sin(np.pi * (0.03 + 0.94 * t)) ** 0.8  # noqa: E731
    return {
        "base-door": {"door": (box([-w / 2 + 0.01, -0.24, 0.0], [w / 2 - 0.01, 0.24, 0.018]), "paint"),
                      "handle": (box([-0.08, 0.17, 0.018], [0.08, 0.19, 0.035]), "steel")},
        "wall-door": {"door": (box([-w / 2 + 0.01, -0.23, 0.0], [w / 2 - 0.01, 0.23, 0.018]), "paint"),
                      "handle": (box([-0.01, -0.2, 0.018], [0.01, -0.1, 0.035]), "steel")},
        "leg": {"leg": (box([-0.02, 0.0, -0.02], [0.02, 0.61, 0.02]), "wood")},
        "chair": {k: (m, "steel" if k == "frame" else "cushion") for k, m in _chair().items()},
        "jar": {"body": (_closed_lathe(lambda t: 0.035 - 0.004 * t**2, 0.1, 20, half), "ceramic"),
                "lid": (moved(_closed_lathe(lambda t: 0.037 + 0 * t, 0.015, 2, half), (0, 0.1, 0)), "steel")},
        "can": {"can": (_closed_lathe(lambda t: 0.025 + 0 * t, 0.08, 2, half), "tin")},
        "plate": {"plate": (_vessel(lambda t: 0.05 + 0.02 * t, 0.012, 0.003, 6, half), "ceramic")},
        "mug": {"mug": (_vessel(lambda t: 0.03 + 0 * t, 0.07, 0.004, 8, half), "glaze")},
        "burner": {"burner": (_closed_lathe(lambda t: 0.05 - 0.01 * t, 0.01, 3, half), "iron")},
        "fruit": {"fruit": (moved(lathe([_profile(apple, 0.0, 0.05, 32)], half), (0, -0.025, 0)), "fruit")},
    }


def _instances(p: KitchenParams, rng: np.random.Generator) -> list:
    """(id, group, offset, angle about +y) of every instance."""
    w = 1.96 / p.units
    out = []
    for i in range(p.units):
        x = -0.98 + (i + 0.5) * w
        out += [(f"base-door-{i}", "base-door", (x, -0.73, -0.64), 0.0), (f"wall-door-{i}", "wall-door", (x, 0.3, -0.75), 0.0)]
    out += [(f"leg-{k}", "leg", (x, -1.0, z), 0.0) for k, (x, z) in enumerate([(-0.31, -0.21), (0.31, -0.21), (-0.31, 0.31), (0.31, 0.31)])]
    out += [(f"chair-{k}", "chair", (x, -1.0, z), a) for k, (x, z, a) in
            enumerate([(-0.48, -0.1, 0.0), (-0.48, 0.2, 0.0), (0.48, -0.1, np.pi), (0.48, 0.2, np.pi)])]
    for s, y in enumerate((-0.08, 0.19, 0.46)):
        out += [(f"jar-{s}-{k}", "jar", (0.885, y, -0.45 + 0.1 * k), rng.uniform(0, 2 * np.pi)) for k in range(p.jars_per_shelf)]
        out += [(f"can-{s}-{k}", "can", (0.775, y, -0.4 + 0.2 * k), 0.0) for k in range(p.cans_per_shelf)]
    out += [(f"plate-{k}", "plate", (x, -0.35, z), 0.0) for k, (x, z) in enumerate([(-0.17, -0.1), (0.17, -0.1), (-0.17, 0.2), (0.17, 0.2)])]
    out += [(f"mug-{k}", "mug", (x, -0.35, z), 0.0) for k, (x, z) in enumerate([(-0.06, -0.12), (0.06, -0.12), (-0.06, 0.24), (0.06, 0.24)])]
    out += [(f"burner-{k}", "burner", (0.2 + dx, -0.43, -0.8 + dz), 0.0) for k, (dx, dz) in
            enumerate([(-0.09, -0.09), (0.09, -0.09), (-0.09, 0.09), (0.09, 0.09)])]
    for k in range(p.fruits):
        a, ring = 2 * np.pi * k / max(p.fruits - 3, 1), k < p.fruits - 3
        pos = (0.045 * np.cos(a), -0.325, 0.05 + 0.045 * np.sin(a)) if ring else (0.025 * (k - p.fruits + 2), -0.29, 0.05)
        out.append((f"fruit-{k}", "fruit", pos, rng.uniform(0, 2 * np.pi)))
    return out


def _unique(p: KitchenParams) -> dict:
    """{id: (Mesh, material)} of the objects that occur once."""
    w = 1.96 / p.units
    out = {}
    for i in range(p.units):
        x0, x1 = -0.98 + i * w + 0.002, -0.98 + (i + 1) * w - 0.002
        out[f"base-cabinet-{i}"] = (box([x0, -1.0, -0.995], [x1, -0.46, -0.64]), "wood-matte")
        out[f"wall-cabinet-{i}"] = (box([x0, 0.05, -0.995], [x1, 0.55, -0.75]), "wood-matte")
    out["counter"] = (box([-0.995, -0.46, -0.995], [0.995, -0.43, -0.6]), "marble")
    out["fridge"] = (box([-0.995, -1.0, -0.55], [-0.66, 0.5, -0.05]), "enamel")
    out["fridge-door-top"] = (box([-0.66, -0.2, -0.545], [-0.64, 0.495, -0.055]), "enamel")
    out["fridge-door-bottom"] = (box([-0.66, -0.995, -0.545], [-0.64, -0.21, -0.055]), "enamel")
    out["fridge-handle-top"] = (box([-0.64, 0.0, -0.12], [-0.62, 0.3, -0.1]), "steel")
    out["fridge-handle-bottom"] = (box([-0.64, -0.6, -0.12], [-0.62, -0.3, -0.1]), "steel")
    for s, y in enumerate((-0.1, 0.17, 0.44)):
        out[f"shelf-{s}"] = (box([0.72, y, -0.5], [0.995, y + 0.02, 0.3]), "wood")
    out["table"] = (box([-0.35, -0.39, -0.25], [0.35, -0.35, 0.35]), "wood")
    out["fruit-bowl"] = (moved(_vessel(lambda t: 0.05 + 0.04 * np.sqrt(t), 0.05, 0.004, 24, p.segments), (0, -0.35, 0.05)), "glaze")
    out["copper-pot"] = (moved(_vessel(lambda t: 0.065 + 0 * t, 0.09, 0.004, 24, p.segments), (0.11, -0.42, -0.71)), "copper")
    kettle = lambda t: 0.02 + 0.05 * np.sin(np.pi * (0.25 + 0.7 * t))  # noqa: E731
    out["kettle"] = (moved(_closed_lathe(kettle, 0.16, 60, p.segments), (0.29, -0.42, -0.89)), "steel")
    for k in range(6):
        out[f"bottle-{k}"] = (moved(_bottle(k, p.segments), (-0.55 + 0.06 * k, -0.43, -0.85 + 0.08 * (k % 2))), f"bottle-{k % 3}")
    for k in range(3):
        out[f"canister-{k}"] = (moved(_closed_lathe(lambda t: 0.035 + 0 * t, 0.14 - 0.02 * k, 20, p.segments // 2), (0.42 + 0.1 * k, -0.43, -0.94)), "ceramic")
    out["toaster"] = (box([0.57, -0.43, -0.84], [0.73, -0.31, -0.72]), "enamel")
    out["microwave"] = (box([-0.95, -0.43, -0.97], [-0.62, -0.23, -0.67]), "enamel")
    out["microwave-door"] = (box([-0.93, -0.41, -0.67], [-0.72, -0.25, -0.66]), "dark-glass")
    out["cutting-board"] = (box([-0.2, -0.43, -0.9], [0.02, -0.415, -0.7]), "wood")
    out["picture"] = (box([-0.995, 0.2, 0.2], [-0.98, 0.5, 0.5]), "picture")
    out["rug"] = (box([-0.45, -1.0, -0.35], [0.45, -0.996, 0.45]), "rug")
    return out


def generate(p: KitchenParams) -> tuple[dict, dict, dict]:
    """(meshes, textures, counts) of the kitchen (cache.scene_folder's ``make_files``)."""
    meshes = {f"{k}.ply": m for k, (m, _) in _unique(p).items()}
    groups = _groups(p)
    for g, shapes in groups.items():
        meshes.update({f"{g}-{s}.ply": m for s, (m, _) in shapes.items()})
    placed = _instances(p, np.random.default_rng(p.seed))
    per_group = {g: sum(m.triangles for m, _ in shapes.values()) for g, shapes in groups.items()}
    objects = len(_unique(p)) + 5 + sum(len(groups[g]) for _, g, _, _ in placed)
    tex = {"wood.png": textures.wood(p.seed, p.texture_size), "tiles.png": textures.tiles(p.seed, p.texture_size),
           "marble.png": textures.marble(p.seed, p.texture_size),
           "picture.png": textures.marble(p.seed + 1, p.texture_size, (0.9, 0.7, 0.35), (0.15, 0.25, 0.5))}
    counts = {"objects": objects, "instances": sum(g in p.instanced for _, g, _, _ in placed), "triangles": int(sum(m.triangles for m in meshes.values())),
              "triangles_placed": int(sum(m.triangles for k, (m, _) in _unique(p).items()) + sum(per_group[g] for _, g, _, _ in placed))}
    return meshes, tex, counts


def _materials(folder, T, rgb) -> dict:
    """The kitchen's BSDFs by name: textured diffuse albedos (bitmaps, a checkerboard), rough plastics
    and rough conductors."""
    bitmap = lambda f, scale=1.0: {"type": "bitmap", "filename": str(folder / f), "to_uv": T().scale([scale, scale, 1])}  # noqa: E731
    plastic = lambda c, a: {"type": "roughplastic", "alpha": a, "diffuse_reflectance": c if isinstance(c, dict) else rgb(c)}  # noqa: E731
    metal = lambda m, a: {"type": "roughconductor", "material": m, "alpha": a}  # noqa: E731
    return {
        "wood": plastic(bitmap("wood.png"), 0.25), "wood-matte": {"type": "diffuse", "reflectance": bitmap("wood.png", 0.5)},
        "marble": plastic(bitmap("marble.png"), 0.08), "paint": plastic([0.55, 0.65, 0.58], 0.15),
        "steel": metal("Al", 0.2), "tin": metal("Cr", 0.3), "copper": metal("Cu", 0.25), "iron": plastic([0.04, 0.04, 0.04], 0.3),
        "enamel": plastic([0.82, 0.82, 0.8], 0.12), "dark-glass": plastic([0.03, 0.03, 0.035], 0.05),
        "ceramic": plastic([0.85, 0.83, 0.75], 0.1), "glaze": plastic([0.25, 0.4, 0.6], 0.08), "cushion": plastic([0.6, 0.15, 0.12], 0.5),
        "fruit": plastic([0.75, 0.15, 0.05], 0.3), "bottle-0": plastic([0.1, 0.3, 0.12], 0.04),
        "bottle-1": plastic([0.35, 0.2, 0.05], 0.04), "bottle-2": plastic([0.6, 0.55, 0.2], 0.04),
        "picture": {"type": "diffuse", "reflectance": bitmap("picture.png")},
        "rug": {"type": "diffuse", "reflectance": {"type": "checkerboard", "color0": rgb([0.55, 0.2, 0.15]),
                                                    "color1": rgb([0.8, 0.7, 0.5]), "to_uv": T().scale([8, 8, 1])}},
    }


def scene_dict(mi, folder, p: KitchenParams, rgb) -> dict:
    """The Mitsuba dict of the kitchen (walls as rectangles, before they are closed)."""
    T = mi.ScalarTransform4f
    mats = _materials(folder, T, rgb)
    wall = lambda c: {"type": "diffuse", "reflectance": rgb(c)}  # noqa: E731
    d = {
        "type": "scene",
        "floor": {"type": "rectangle", "to_world": T().translate([0, -1, 0]).rotate([1, 0, 0], -90),
                  "bsdf": {"type": "diffuse", "reflectance": {"type": "bitmap", "filename": str(folder / "tiles.png"),
                                                              "to_uv": T().scale([2, 2, 1])}}},
        "ceiling": {"type": "rectangle", "to_world": T().translate([0, 1, 0]).rotate([1, 0, 0], 90), "bsdf": wall([0.85, 0.85, 0.83])},
        "back": {"type": "rectangle", "to_world": T().translate([0, 0, -1]), "bsdf": wall([0.8, 0.76, 0.66])},
        "left-wall": {"type": "rectangle", "to_world": T().translate([-1, 0, 0]).rotate([0, 1, 0], 90), "bsdf": wall([0.7, 0.72, 0.6])},
        "right-wall": {"type": "rectangle", "to_world": T().translate([1, 0, 0]).rotate([0, 1, 0], -90), "bsdf": wall([0.78, 0.7, 0.6])},
    }
    # one BSDF object per material, referenced by its shapes: a frame's kernels trace every distinct
    # BSDF the scene holds, so one per shape would make each G-buffer and path-tracing call slower
    d.update({f"mat-{m}": bsdf for m, bsdf in mats.items()})
    ref = lambda m: {"type": "ref", "id": f"mat-{m}"}  # noqa: E731
    for oid, (_, mat) in _unique(p).items():
        d[oid] = cache.mesh_shape(folder, f"{oid}.ply", ref(mat))
    for g, shapes in _groups(p).items():
        d[g] = {"type": "shapegroup", **{s: cache.mesh_shape(folder, f"{g}-{s}.ply", ref(mat)) for s, (_, mat) in shapes.items()}}
    groups = _groups(p)
    for g in set(groups) - set(p.instanced):
        del d[g]
    for iid, g, offset, angle in _instances(p, np.random.default_rng(p.seed)):
        to_world = T().translate(list(offset)).rotate([0, 1, 0], float(np.degrees(angle)))
        if g in p.instanced:
            d[iid] = {"type": "instance", "shapegroup": {"type": "ref", "id": g}, "to_world": to_world}
            continue
        for s, (_, mat) in groups[g].items():  # a copy: one mesh per shape, ids INSTANCE or INSTANCE-SHAPE
            key = iid if len(groups[g]) == 1 else f"{iid}-{s}"
            d[key] = {**cache.mesh_shape(folder, f"{g}-{s}.ply", ref(mat)), "to_world": to_world}
    return d
