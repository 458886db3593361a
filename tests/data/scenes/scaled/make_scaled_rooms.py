"""Write one point-lit room at three scales: room_s1.xml (metres), room_s100.xml (centimetres) and
room_s1000.xml (millimetres), each with its boxes (``.boxes.json``) and its movable crate's declared
range (``.movable.json``, a ``scene.movable`` entry), every length of all three multiplied by the
scale and the point light's intensity by its square (the same image at every scale).

The room is [-1, 1]^3 at scale 1, open towards +z where the cameras stand; walls are grown 1 % in
their own plane so no pixel-centre ray slips through a seam. Run from anywhere:
``python tests/data/scenes/scaled/make_scaled_rooms.py`` (tests check the files are its output).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

SCALES = (1, 100, 1000)
WALLS = (  # id, rotation (axis, degrees) or None, translation axis and side, reflectance
    ("floor", ("x", -90), ("y", -1), "0.6, 0.58, 0.52"),
    ("ceiling", ("x", 90), ("y", 1), "0.72, 0.72, 0.68"),
    ("back", None, ("z", -1), "0.72, 0.72, 0.68"),
    ("left", ("y", 90), ("x", -1), "0.65, 0.2, 0.18"),
    ("right", ("y", -90), ("x", 1), "0.2, 0.55, 0.25"),
)
CRATE = {"half": (0.22, 0.22, 0.22), "at": (-0.3, -0.78, -0.25), "angle": 20.0}
BALL = {"centre": (0.5, -0.75, -0.1), "radius": 0.25}
LIGHT = {"position": (0.0, 0.62, 0.1), "intensity": 2.5}
BOXES = {"light_box": [[-0.45, 0.45, -0.35], [0.45, 0.78, 0.45]],
         "camera_box": [[-0.35, -0.25, 3.0], [0.35, 0.3, 3.7]],
         "target_box": [[-0.2, -0.5, -0.3], [0.2, 0.05, 0.1]]}
MOVABLE = {"object": "crate", "translation": [[-0.25, 0.0, -0.1], [0.15, 0.0, 0.3]], "angle": [0.0, 40.0]}


def _n(v: float) -> str:
    return repr(round(float(v), 9))


def _wall(wid: str, rot, shift, rgb: str, s: float) -> str:
    r = f'<rotate {rot[0]}="1" angle="{rot[1]}"/>' if rot else ""
    return (f'    <shape type="rectangle" id="{wid}">\n'
            f'        <transform name="to_world"><scale value="{_n(1.01 * s)}"/>{r}'
            f'<translate {shift[0]}="{_n(shift[1] * s)}"/></transform>\n'
            f'        <bsdf type="diffuse"><rgb name="reflectance" value="{rgb}"/></bsdf>\n    </shape>\n')


def scene_xml(s: float) -> str:
    hx, hy, hz = (h * s for h in CRATE["half"])
    cx, cy, cz = (c * s for c in CRATE["at"])
    bx, by, bz = (c * s for c in BALL["centre"])
    lx, ly, lz = (c * s for c in LIGHT["position"])
    return (
        '<?xml version="1.0" encoding="utf-8"?>\n'
        f'<!-- Written by make_scaled_rooms.py: the point-lit test room at scale {s:g} (all lengths x {s:g}). -->\n'
        '<scene version="3.0.0">\n'
        + "".join(_wall(*w, s) for w in WALLS)
        + '    <shape type="cube" id="crate">\n'
        f'        <transform name="to_world"><scale x="{_n(hx)}" y="{_n(hy)}" z="{_n(hz)}"/>'
        f'<rotate y="1" angle="{CRATE["angle"]}"/><translate x="{_n(cx)}" y="{_n(cy)}" z="{_n(cz)}"/></transform>\n'
        '        <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.45, 0.2"/></bsdf>\n    </shape>\n'
        f'    <shape type="sphere" id="ball">\n        <point name="center" x="{_n(bx)}" y="{_n(by)}" z="{_n(bz)}"/>\n'
        f'        <float name="radius" value="{_n(BALL["radius"] * s)}"/>\n'
        '        <bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.45, 0.7"/></bsdf>\n    </shape>\n'
        f'    <emitter type="point" id="light">\n        <point name="position" x="{_n(lx)}" y="{_n(ly)}" z="{_n(lz)}"/>\n'
        f'        <rgb name="intensity" value="{", ".join([_n(LIGHT["intensity"] * s * s)] * 3)}"/>\n    </emitter>\n'
        '</scene>\n')


def scaled(v, s: float):
    return [scaled(x, s) for x in v] if isinstance(v, list) else round(float(v) * s, 9)


def files(s: float) -> dict:
    """{file name: text} of the room at scale ``s``."""
    stem = f"room_s{s:g}"
    movable = {**MOVABLE, "translation": scaled(MOVABLE["translation"], s)}
    return {f"{stem}.xml": scene_xml(s),
            f"{stem}.boxes.json": json.dumps({k: scaled(v, s) for k, v in BOXES.items()}) + "\n",
            f"{stem}.movable.json": json.dumps(movable) + "\n"}


def write(out_dir: Path) -> list[Path]:
    out = []
    for s in SCALES:
        for name, text in files(s).items():
            p = Path(out_dir) / name
            p.write_text(text, encoding="utf-8")
            out.append(p)
    return out


if __name__ == "__main__":
    for p in write(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent):
        print(p)
