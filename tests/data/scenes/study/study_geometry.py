"""Meshes of the held-out study scene (make_study.py): bookcases, books, chairs, desk, sideboard,
metal and glossy objects and a potted plant, as ``rrf.scene.generated.mesh.Mesh`` in metres.

Each builder takes its placement and a numpy Generator (the only source of randomness) and returns
meshes in world coordinates; y is up. A piece of furniture is built in its own frame (back at local
z = 0, front toward +z, left end at local x = 0) and placed by ``mesh.moved`` (turn about +y, then
offset).
"""
from __future__ import annotations

import numpy as np

from rrf.scene.generated.mesh import Mesh, box, lathe, merge, moved, tube, without_degenerate

BOARD = 0.022  # bookcase board thickness, m
PLINTH = 0.07  # height of a bookcase's bottom board top above the floor, m


def grid_faces(rows: int, cols: int) -> np.ndarray:
    """Faces of a (rows, cols) vertex grid (row-major), two triangles per cell."""
    r, c = np.meshgrid(np.arange(rows - 1), np.arange(cols - 1), indexing="ij")
    a, b, d, e = r * cols + c, r * cols + c + 1, (r + 1) * cols + c, (r + 1) * cols + c + 1
    return np.concatenate([np.stack([a, d, b], -1).reshape(-1, 3), np.stack([b, d, e], -1).reshape(-1, 3)])


def bookcase(width: float, height: float, depth: float, shelves: int) -> tuple[Mesh, list]:
    """(carcass, shelf levels) of a bookcase in its own frame: two sides, a plinth, a top, ``shelves``
    boards that books stand on and a thin back. Levels: per shelf (y of its top, clear height above)."""
    parts = [box([0, 0, 0], [BOARD, height, depth]), box([width - BOARD, 0, 0], [width, height, depth]),
             box([BOARD, height - BOARD, 0], [width - BOARD, height, depth]),
             box([BOARD, 0, 0], [width - BOARD, PLINTH, depth]), box([BOARD, 0, 0], [width - BOARD, height, 0.008])]
    spacing = (height - BOARD - PLINTH) / shelves
    levels = []
    for k in range(shelves):
        y = PLINTH + k * spacing
        if k:
            parts.append(box([BOARD, y - BOARD, 0.008], [width - BOARD, y, depth]))
        levels.append((y, spacing - (BOARD if k < shelves - 1 else 0.0)))
    return merge(parts), levels


def shelf_books(x0: float, x1: float, y: float, clear: float, depth: float, rng: np.random.Generator) -> list:
    """Books standing on one shelf from ``x0`` to ``x1`` (bookcase frame), as (box mesh, book index)
    pairs: random thickness 1.5-6 cm, height 55-92 % of the clear height, depth, thin gaps (1-8 mm),
    now and then a wider gap, a book leaning on its neighbour, or a short stack lying flat."""
    books, x = [], x0 + rng.uniform(0.0, 0.03)
    while True:
        kind = rng.random()
        if kind < 0.06 and x1 - x > 0.3:  # a stack lying flat
            w = rng.uniform(0.16, 0.24)
            top = y
            for _ in range(int(rng.integers(2, 6))):
                t = rng.uniform(0.02, 0.05)
                d = rng.uniform(0.6, 0.9) * depth
                s = rng.uniform(-0.01, 0.01)
                books.append(box([x + s, top, 0.02], [x + s + w, top + t, 0.02 + d]))
                top += t
            x += w + rng.uniform(0.01, 0.03)
            continue
        t = rng.uniform(0.015, 0.06)
        if x + t > x1:
            break
        h = rng.uniform(0.55, 0.92) * clear
        d = rng.uniform(0.55, 0.95) * depth
        b = box([x, y, 0.02], [x + t, y + h, 0.02 + d])
        if kind > 0.97 and x + t + h * 0.35 < x1:  # leaning: turned about z around its lower right edge
            ang = -rng.uniform(0.15, 0.3)
            c, s = np.cos(ang), np.sin(ang)
            p = b.positions - [x + t, y, 0.0]
            p = np.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1], p[:, 2]], -1) + [x + t, y, 0.0]
            b = Mesh(p, b.faces, b.uv)
            x += h * np.sin(-ang)
        books.append(b)
        x += t + (rng.uniform(0.04, 0.14) if rng.random() < 0.04 else rng.uniform(0.001, 0.008))
    return books


def chair(rng: np.random.Generator) -> Mesh:
    """A wooden chair in its own frame: seat 44 x 44 cm at 45 cm centred on the origin, back at +z."""
    h, s, leg = 0.45, 0.22, 0.035
    parts = [box([-s, h - 0.04, -s], [s, h, s])]
    for ix in (-1, 1):
        for iz in (-1, 1):
            top = 0.92 if iz > 0 else h - 0.04
            parts.append(box([ix * s - (leg if ix > 0 else 0), 0, iz * s - (leg if iz > 0 else 0)],
                             [ix * s + (0 if ix > 0 else leg), top, iz * s + (0 if iz > 0 else leg)]))
    for k in range(3):
        y = 0.6 + 0.11 * k
        parts.append(box([-s + leg, y, s - 0.03], [s - leg, y + 0.05, s - 0.01]))
    for iz in (-1, 1):  # stretchers between the legs
        parts.append(box([-s + leg, 0.15, iz * s - 0.012], [s - leg, 0.18, iz * s + 0.012]))
    return merge(parts)


def desk(x0: float, x1: float, z0: float, z1: float, height: float) -> tuple[Mesh, Mesh]:
    """(wood, drawer fronts) of a writing desk: a top, four legs, a drawer block under the right end."""
    t, leg = 0.035, 0.05
    parts = [box([x0, height - t, z0], [x1, height, z1])]
    for x in (x0 + 0.03, x1 - 0.03 - leg):
        for z in (z0 + 0.03, z1 - 0.03 - leg):
            parts.append(box([x, 0, z], [x + leg, height - t, z + leg]))
    parts.append(box([x1 - 0.45, height - 0.2, z0 + 0.06], [x1 - 0.08, height - t, z1 - 0.06]))
    fronts = [box([x1 - 0.44, height - 0.19 + 0.08 * k, z1 - 0.06], [x1 - 0.09, height - 0.12 + 0.08 * k, z1 - 0.045])
              for k in range(2)]
    return merge(parts), merge(fronts)


def sideboard(x0: float, x1: float, z0: float, z1: float, height: float, doors: int) -> tuple[Mesh, Mesh, Mesh]:
    """(body, doors, handles) of a sideboard standing against the +x wall, its doors facing -x."""
    body = merge([box([x0, 0.06, z0], [x1, height, z1]), box([x0 + 0.03, 0, z0 + 0.03], [x1, 0.06, z1 - 0.03])])
    w = (z1 - z0 - 0.02) / doors
    door_list, handles = [], []
    for k in range(doors):
        a, b = z0 + 0.01 + k * w + 0.003, z0 + 0.01 + (k + 1) * w - 0.003
        door_list.append(box([x0 - 0.018, 0.1, a], [x0, height - 0.04, b]))
        zc = b - 0.05 if k % 2 == 0 else a + 0.05
        handles.append(box([x0 - 0.045, height - 0.3, zc - 0.008], [x0 - 0.018, height - 0.14, zc + 0.008]))
    return body, merge(door_list), merge(handles)


def vase(at, height: float, segments: int = 48) -> Mesh:
    """A bellied vase (outside and lip; open top) standing at ``at``."""
    t = np.linspace(0.0, 1.0, 24)
    r = height * (0.16 + 0.18 * np.sin(np.pi * (0.15 + 0.8 * t)) - 0.08 * t)
    outside = np.stack([np.r_[0.0, r], np.r_[0.0, t * height]], -1)
    inside = np.r_[[[r[-1], height]], np.stack([r[-1:-6:-1] - 0.006, height - np.linspace(0.0, 0.1 * height, 5)], -1)]
    return moved(lathe([outside, inside], segments), at)


def sphere(centre, radius: float, rings: int = 24, segments: int = 48) -> Mesh:
    th = np.linspace(0.0, np.pi, rings + 1)
    prof = np.stack([radius * np.sin(th), -radius * np.cos(th)], -1)
    return moved(lathe([prof], segments), centre)


def candlestick(at, height: float) -> Mesh:
    prof = np.array([[0.0, 0.0], [0.05, 0.0], [0.05, 0.012], [0.015, 0.03], [0.012, height - 0.03],
                     [0.03, height - 0.015], [0.03, height], [0.0, height]])
    return moved(lathe([prof], 32), at)


def bowl(at, radius: float, height: float) -> Mesh:
    t = np.linspace(0.0, 1.0, 10)
    outside = np.stack([np.r_[0.0, radius * (0.45 + 0.55 * np.sin(0.5 * np.pi * t))], np.r_[0.0, height * t]], -1)
    inside = np.stack([radius * (0.45 + 0.55 * np.sin(0.5 * np.pi * t[::-1])) - 0.006, 0.008 + (height - 0.008) * t[::-1]], -1)
    return moved(lathe([outside, np.r_[inside, [[0.0, 0.008]]]], 40), at)


def desk_lamp(at) -> tuple[Mesh, Mesh]:
    """(brass base and arm, shade) of a desk lamp standing at ``at``."""
    base = lathe([np.array([[0.0, 0.0], [0.09, 0.0], [0.09, 0.015], [0.02, 0.03], [0.0, 0.03]])], 40)
    arm_pts = np.array([[0.0, 0.03, 0.0], [0.0, 0.3, 0.02], [0.04, 0.42, 0.12], [0.08, 0.45, 0.2]])
    arm = tube(arm_pts, 0.008, 10)
    shade_prof = np.array([[0.025, -0.005], [0.105, -0.125], [0.11, -0.12], [0.03, 0.0]])  # inner sheet down, outer up
    shade = moved(lathe([shade_prof], 40), (0.08, 0.5, 0.2))
    return moved(merge([base, arm]), at), moved(shade, at)


def pot(at, radius: float, height: float) -> tuple[Mesh, Mesh]:
    """(terracotta pot with its rim, soil disk) standing at ``at``."""
    wall = np.array([[0.0, 0.0], [0.7 * radius, 0.0], [radius, height], [radius + 0.015, height],
                     [radius + 0.015, height + 0.03], [radius - 0.012, height + 0.03], [0.7 * radius - 0.012, 0.02]])
    soil = np.array([[radius - 0.02, height - 0.03], [0.0, height - 0.03]])
    return moved(lathe([wall], 48), at), moved(lathe([soil], 48), at)


def _leaf(base, axis, length: float, width: float, droop: float) -> Mesh:
    """One leaf: a 7 x 3 grid along ``axis`` from ``base``, its width a sine profile, bent down by
    ``droop`` (fraction of the length) and folded along its midrib."""
    side = np.cross(axis, [0.0, 1.0, 0.0])
    side /= max(np.linalg.norm(side), 1e-9)
    up = np.cross(side, axis)
    u = np.linspace(0.0, 1.0, 7)[:, None, None]
    v = np.array([-1.0, 0.0, 1.0])[None, :, None]
    half = 0.5 * width * length * np.sin(np.pi * u) ** 0.7
    p = (base + axis * u * length + side * v * half + up * (0.25 * np.abs(v) * half - droop * length * u**2))
    return Mesh(p.reshape(-1, 3), grid_faces(7, 3))


def plant(centre_top, stems: int, leaves: int, rng: np.random.Generator) -> tuple[Mesh, list]:
    """(stems, leaf meshes: one per stem) of a potted plant whose stems leave the soil at
    ``centre_top``: curved stems 0.55-0.95 m long leaning outward, leaves 8-14 cm long along their
    upper 70 %, at random yaw and elevation."""
    stem_meshes, leaf_meshes = [], []
    per = np.full(stems, leaves // stems) + (np.arange(stems) < leaves % stems)
    for s in range(stems):
        yaw = 2 * np.pi * s / stems + rng.uniform(-0.25, 0.25)
        tilt = rng.uniform(0.12, 0.65)
        length = rng.uniform(0.55, 0.95)
        base = np.asarray(centre_top) + rng.uniform(0.0, 0.06) * np.array([np.cos(yaw), 0.0, np.sin(yaw)])
        lean = np.array([np.sin(tilt) * np.cos(yaw), np.cos(tilt), np.sin(tilt) * np.sin(yaw)])
        t = np.linspace(0.0, 1.0, 14)[:, None]
        curve = (1 - t) ** 2 * base + 2 * t * (1 - t) * (base + [0.0, 0.5 * length, 0.0]) + t**2 * (base + length * lean)
        stem_meshes.append(tube(curve, np.linspace(0.007, 0.003, 14), 6))
        arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))]
        at = np.sort(rng.uniform(0.3, 1.0, per[s])) * arc[-1]
        group = []
        for a in at:
            b = np.array([np.interp(a, arc, curve[:, k]) for k in range(3)])
            ly, el = rng.uniform(0, 2 * np.pi), rng.uniform(-0.3, 0.7)
            axis = np.array([np.cos(el) * np.cos(ly), np.sin(el), np.cos(el) * np.sin(ly)])
            group.append(_leaf(b, axis, rng.uniform(0.08, 0.14), rng.uniform(0.3, 0.42), rng.uniform(0.05, 0.25)))
        leaf_meshes.append(without_degenerate(merge(group)))
    return merge(stem_meshes), leaf_meshes


def picture(wall_x: float, inward: float, z0: float, z1: float, y0: float, y1: float) -> tuple[Mesh, Mesh]:
    """(frame, canvas) of a picture on the wall at x = ``wall_x``; ``inward``: +1 or -1, toward the room."""
    def slab(a, b, za, zb, ya, yb):
        xs = sorted([wall_x + inward * a, wall_x + inward * b])
        return box([xs[0], ya, za], [xs[1], yb, zb])

    f = 0.04
    frame = merge([slab(0.0, 0.03, z0, z1, y0, y0 + f), slab(0.0, 0.03, z0, z1, y1 - f, y1),
                   slab(0.0, 0.03, z0, z0 + f, y0 + f, y1 - f), slab(0.0, 0.03, z1 - f, z1, y0 + f, y1 - f)])
    return frame, slab(0.0, 0.012, z0 + f, z1 - f, y0 + f, y1 - f)
