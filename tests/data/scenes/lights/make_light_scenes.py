"""Writes the scenes lit by their own emitters (run from the repository root; deterministic, no
randomness): ``python tests/data/scenes/lights/make_light_scenes.py``.

- ``cornell_mm``: the Cornell box as its measured data gives it, in millimetres (0-556 along x and z,
  0-548.8 high), every part an OBJ mesh, lit by its one area luminaire (130 x 105 mm, 0.5 mm below
  the ceiling), open at the front; the camera outside looking in.
- ``window_env``: a closed room (metres) with a window in its left wall, lit only by an environment
  map (a sky gradient with a bright sun patch, ``sky.exr``) seen through it; its sidecar declares
  the window's opening as a portal (rrf.scene.portals), which the environment's direct light is
  sampled through.
- ``two_area``: a room (metres) with two rectangular area lights of different colours.
- ``cornell_mm_point``: ``cornell_mm`` with its luminaire replaced by one point light (a light box in
  its sidecar: the light moves), the point-lit peer of the benchmarks' timings.
- ``cornell_mm_two_point``: ``cornell_mm`` lit by two point lights of different colours (``warm``,
  ``cool``) inside the same light box: one RRF of a unit point light gives both lights' indirect light.
- ``spot_room``: a room (metres) lit by one spot light near the ceiling, aimed down across the
  room at the back wall's left half (turning it about the vertical sweeps its pool of light from
  the red left wall across the back one); the
  tests and benchmarks declare it movable (``scene.movable``, rrf.scene.spot_lights).
  ``spot_room_fixed`` is the same room under another name, its spot fixed: the peer of the timings.
Boxes beside the other scenes (``FILE.boxes.json``) hold no light box: their lights stay fixed.
"""
from __future__ import annotations

import json
import os

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))

# Cornell box quads (mm), each as four corners in order, from the box's published measurements
CORNELL = {
    "floor": [(552.8, 0, 0), (0, 0, 0), (0, 0, 559.2), (549.6, 0, 559.2)],
    "ceiling": [(556.0, 548.8, 0), (556.0, 548.8, 559.2), (0, 548.8, 559.2), (0, 548.8, 0)],
    "back": [(549.6, 0, 559.2), (0, 0, 559.2), (0, 548.8, 559.2), (556.0, 548.8, 559.2)],
    "green_wall": [(0, 0, 559.2), (0, 0, 0), (0, 548.8, 0), (0, 548.8, 559.2)],
    "red_wall": [(552.8, 0, 0), (549.6, 0, 559.2), (556.0, 548.8, 559.2), (556.0, 548.8, 0)],
    "luminaire": [(343.0, 548.3, 227.0), (343.0, 548.3, 332.0), (213.0, 548.3, 332.0), (213.0, 548.3, 227.0)],
}
SHORT_BLOCK = [
    [(130.0, 165.0, 65.0), (82.0, 165.0, 225.0), (240.0, 165.0, 272.0), (290.0, 165.0, 114.0)],
    [(290.0, 0.0, 114.0), (290.0, 165.0, 114.0), (240.0, 165.0, 272.0), (240.0, 0.0, 272.0)],
    [(130.0, 0.0, 65.0), (130.0, 165.0, 65.0), (290.0, 165.0, 114.0), (290.0, 0.0, 114.0)],
    [(82.0, 0.0, 225.0), (82.0, 165.0, 225.0), (130.0, 165.0, 65.0), (130.0, 0.0, 65.0)],
    [(240.0, 0.0, 272.0), (240.0, 165.0, 272.0), (82.0, 165.0, 225.0), (82.0, 0.0, 225.0)],
]
TALL_BLOCK = [
    [(423.0, 330.0, 247.0), (265.0, 330.0, 296.0), (314.0, 330.0, 456.0), (472.0, 330.0, 406.0)],
    [(423.0, 0.0, 247.0), (423.0, 330.0, 247.0), (472.0, 330.0, 406.0), (472.0, 0.0, 406.0)],
    [(472.0, 0.0, 406.0), (472.0, 330.0, 406.0), (314.0, 330.0, 456.0), (314.0, 0.0, 456.0)],
    [(314.0, 0.0, 456.0), (314.0, 330.0, 456.0), (265.0, 330.0, 296.0), (265.0, 0.0, 296.0)],
    [(265.0, 0.0, 296.0), (265.0, 330.0, 296.0), (423.0, 330.0, 247.0), (423.0, 0.0, 247.0)],
]


def _write_obj(path: str, quads) -> None:
    """An OBJ of quads (two triangles each, no normals: flat shading), corners as given."""
    lines, base = [], 1
    for quad in quads:
        lines += [f"v {x:g} {y:g} {z:g}" for x, y, z in quad]
        lines += [f"f {base} {base + 1} {base + 2}", f"f {base} {base + 2} {base + 3}"]
        base += 4
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines) + "\n")


def _facing(quads, inside) -> list:
    """Each quad ordered so that its normal (right-handed, Mitsuba's OBJ convention) faces ``inside``."""
    out = []
    for q in quads:
        p = np.asarray(q, np.float64)
        n = np.cross(p[1] - p[0], p[2] - p[0])
        out.append(q if np.dot(n, np.asarray(inside) - p.mean(0)) > 0 else q[::-1])
    return out


def cornell_mm() -> None:
    folder = os.path.join(HERE, "cornell_mm_meshes")
    os.makedirs(folder, exist_ok=True)
    centre = (278.0, 274.4, 279.6)
    for name, quad in CORNELL.items():
        inside = (278.0, 0.0, 279.6) if name == "luminaire" else centre  # the luminaire faces down
        _write_obj(os.path.join(folder, f"{name}.obj"), _facing([quad], inside))
    for name, block in (("short_block", SHORT_BLOCK), ("tall_block", TALL_BLOCK)):
        c = np.asarray(block[0], np.float64).mean(0) * [1, 0.5, 1]
        _write_obj(os.path.join(folder, f"{name}.obj"), [q[::-1] for q in _facing(block, c)])
    colours = {"floor": "white", "ceiling": "white", "back": "white", "green_wall": "green", "red_wall": "red",
               "short_block": "white", "tall_block": "white"}
    shapes = "\n".join(f'    <shape type="obj" id="{n}"><string name="filename" value="cornell_mm_meshes/{n}.obj"/>'
                       f'<ref id="{c}"/></shape>' for n, c in colours.items())
    xml = f"""<?xml version="1.0" encoding="utf-8"?>
<!-- The Cornell box as its measured data gives it: millimetres, OBJ meshes, one area luminaire
     (written by make_light_scenes.py). No sensor: the camera comes from cornell_mm.boxes.json. -->
<scene version="3.0.0">
    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.725, 0.71, 0.68"/></bsdf>
    <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.63, 0.065, 0.05"/></bsdf>
    <bsdf type="diffuse" id="green"><rgb name="reflectance" value="0.14, 0.45, 0.091"/></bsdf>
{shapes}
    <shape type="obj" id="luminaire"><string name="filename" value="cornell_mm_meshes/luminaire.obj"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.78, 0.78, 0.78"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="17, 12, 4"/></emitter>
    </shape>
</scene>
"""
    _write(os.path.join(HERE, "cornell_mm.xml"), xml)
    _boxes("cornell_mm", [[220, 230, -820], [336, 316, -700]], [[238, 233, 240], [318, 313, 320]], [34, 44])
    lum = xml[xml.index('    <shape type="obj" id="luminaire">'):xml.index("</scene>")]
    point = ('    <emitter type="point" id="light"><point name="position" x="278" y="450" z="279.5"/>'
             '<rgb name="intensity" value="116000, 82000, 27000"/></emitter>\n')
    _write(os.path.join(HERE, "cornell_mm_point.xml"), xml.replace(lum, point).replace(
        "one area luminaire\n     (written", "its luminaire replaced by\n     one point light (written"))
    _boxes("cornell_mm_point", [[220, 230, -820], [336, 316, -700]], [[238, 233, 240], [318, 313, 320]], [34, 44],
           light_box=[[200, 400, 200], [356, 480, 360]])
    two = ('    <emitter type="point" id="warm"><point name="position" x="230" y="450" z="250"/>'
           '<rgb name="intensity" value="80000, 55000, 18000"/></emitter>\n'
           '    <emitter type="point" id="cool"><point name="position" x="330" y="440" z="320"/>'
           '<rgb name="intensity" value="25000, 35000, 60000"/></emitter>\n')
    _write(os.path.join(HERE, "cornell_mm_two_point.xml"), xml.replace(lum, two).replace(
        "one area luminaire\n     (written", "its luminaire replaced by\n     two point lights (written"))
    _boxes("cornell_mm_two_point", [[220, 230, -820], [336, 316, -700]], [[238, 233, 240], [318, 313, 320]], [34, 44],
           light_box=[[200, 400, 200], [356, 480, 360]])


def _sky(path: str) -> None:
    """A 64 x 32 latitude-longitude sky: blue overhead, pale at the horizon, a dim ground, and a
    bright 3 x 3-texel sun patch; written as an EXR by Mitsuba."""
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    h, w = 32, 64
    v = (np.arange(h) + 0.5) / h  # 0 at the zenith
    up = np.cos(np.pi * v)[:, None, None]
    zen, hor, ground = np.array([0.25, 0.45, 1.0]), np.array([1.0, 1.0, 1.0]), np.array([0.25, 0.22, 0.2])
    t = np.clip(up, 0, 1)
    img = np.where(up > 0, hor + (zen - hor) * t, ground * np.ones_like(t)) * np.ones((1, w, 1))
    img[9:12, 46:49] = 400.0
    mi.Bitmap(img.astype(np.float32)).write(path)


# window_env's window: the opening of its left wall (x = -2, z -0.6..0.6, y 1..2), corners in order
WINDOW = [[-2.0, 1.0, -0.6], [-2.0, 1.0, 0.6], [-2.0, 2.0, 0.6], [-2.0, 2.0, -0.6]]


def window_env() -> None:
    _sky(os.path.join(HERE, "sky.exr"))
    grey = '<ref id="plaster"/>'
    xml = f"""<?xml version="1.0" encoding="utf-8"?>
<!-- A closed room (metres, x -2..2, y 0..2.6, z -2.5..2.5) with a 1.2 x 1 m window in its left wall,
     lit only by an environment map seen through it (written by make_light_scenes.py). -->
<scene version="3.0.0">
    <bsdf type="diffuse" id="plaster"><rgb name="reflectance" value="0.7, 0.68, 0.65"/></bsdf>
    <emitter type="envmap"><string name="filename" value="sky.exr"/><float name="scale" value="1"/></emitter>
    <shape type="rectangle" id="floor"><transform name="to_world"><scale x="2" y="2.5"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.45, 0.35, 0.25"/></bsdf></shape>
    <shape type="rectangle" id="ceiling"><transform name="to_world"><scale x="2" y="2.5"/><rotate x="1" angle="90"/><translate y="2.6"/></transform>{grey}</shape>
    <shape type="rectangle" id="back"><transform name="to_world"><scale x="2" y="1.3"/><translate y="1.3" z="-2.5"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.5, 0.45"/></bsdf></shape>
    <shape type="rectangle" id="front"><transform name="to_world"><scale x="2" y="1.3"/><rotate y="1" angle="180"/><translate y="1.3" z="2.5"/></transform>{grey}</shape>
    <shape type="rectangle" id="right"><transform name="to_world"><scale x="2.5" y="1.3"/><rotate y="1" angle="-90"/><translate x="2" y="1.3"/></transform>{grey}</shape>
    <!-- the left wall (x = -2) around the window (z -0.6..0.6, y 1..2): four panels -->
    <shape type="rectangle" id="left_below"><transform name="to_world"><scale x="2.5" y="0.5"/><rotate y="1" angle="90"/><translate x="-2" y="0.5"/></transform>{grey}</shape>
    <shape type="rectangle" id="left_above"><transform name="to_world"><scale x="2.5" y="0.3"/><rotate y="1" angle="90"/><translate x="-2" y="2.3"/></transform>{grey}</shape>
    <shape type="rectangle" id="left_back"><transform name="to_world"><scale x="0.95" y="0.5"/><rotate y="1" angle="90"/><translate x="-2" y="1.5" z="-1.55"/></transform>{grey}</shape>
    <shape type="rectangle" id="left_front"><transform name="to_world"><scale x="0.95" y="0.5"/><rotate y="1" angle="90"/><translate x="-2" y="1.5" z="1.55"/></transform>{grey}</shape>
    <shape type="cube" id="table"><transform name="to_world"><scale x="0.6" y="0.35" z="0.4"/><translate x="0.3" y="0.35" z="-0.8"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.25, 0.2"/></bsdf></shape>
</scene>
"""
    _write(os.path.join(HERE, "window_env.xml"), xml)
    _boxes("window_env", [[-0.8, 1.0, 1.6], [0.8, 1.6, 2.2]], [[-0.8, 0.2, -1.6], [0.8, 1.2, -0.4]], [50, 70],
           portals=[WINDOW])


# The walls, floor, ceiling and crate of two_area and spot_room (metres, x -2..2, y 0..2.6, z -2.5..2.5).
ROOM = """    <bsdf type="diffuse" id="plaster"><rgb name="reflectance" value="0.7, 0.68, 0.65"/></bsdf>
    <shape type="rectangle" id="floor"><transform name="to_world"><scale x="2" y="2.5"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.45, 0.35, 0.25"/></bsdf></shape>
    <shape type="rectangle" id="ceiling"><transform name="to_world"><scale x="2" y="2.5"/><rotate x="1" angle="90"/><translate y="2.6"/></transform><ref id="plaster"/></shape>
    <shape type="rectangle" id="back"><transform name="to_world"><scale x="2" y="1.3"/><translate y="1.3" z="-2.5"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.5, 0.45"/></bsdf></shape>
    <shape type="rectangle" id="front"><transform name="to_world"><scale x="2" y="1.3"/><rotate y="1" angle="180"/><translate y="1.3" z="2.5"/></transform><ref id="plaster"/></shape>
    <shape type="rectangle" id="left"><transform name="to_world"><scale x="2.5" y="1.3"/><rotate y="1" angle="90"/><translate x="-2" y="1.3"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.2, 0.2"/></bsdf></shape>
    <shape type="rectangle" id="right"><transform name="to_world"><scale x="2.5" y="1.3"/><rotate y="1" angle="-90"/><translate x="2" y="1.3"/></transform><ref id="plaster"/></shape>
    <shape type="cube" id="crate"><transform name="to_world"><scale value="0.4"/><rotate y="1" angle="25"/><translate x="-0.4" y="0.4" z="-1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.2"/></bsdf></shape>
"""


def two_area() -> None:
    xml = """<?xml version="1.0" encoding="utf-8"?>
<!-- A closed room (metres, x -2..2, y 0..2.6, z -2.5..2.5) with two rectangular area lights: a warm
     ceiling panel and a cool one on the right wall (written by make_light_scenes.py). -->
<scene version="3.0.0">
""" + ROOM + """    <shape type="rectangle" id="ceiling_panel"><transform name="to_world"><scale x="0.5" y="0.3"/><rotate x="1" angle="90"/><translate x="-0.3" y="2.58" z="-0.8"/></transform>
        <emitter type="area"><rgb name="radiance" value="12, 10, 7"/></emitter></shape>
    <shape type="rectangle" id="wall_panel"><transform name="to_world"><scale x="0.3" y="0.3"/><rotate y="1" angle="-90"/><translate x="1.98" y="1.5" z="-1.2"/></transform>
        <emitter type="area"><rgb name="radiance" value="4, 6, 12"/></emitter></shape>
</scene>
"""
    _write(os.path.join(HERE, "two_area.xml"), xml)
    _boxes("two_area", [[-0.8, 1.0, 1.6], [0.8, 1.6, 2.2]], [[-0.8, 0.2, -1.8], [0.8, 1.2, -0.6]], [50, 70])


SPOT_ROOM = """<?xml version="1.0" encoding="utf-8"?>
<!-- A closed room (metres, x -2..2, y 0..2.6, z -2.5..2.5) lit by one spot light near the ceiling,
     aimed down across the room at its back wall's left half (written by make_light_scenes.py). -->
<scene version="3.0.0">
""" + ROOM + """    <emitter type="spot" id="spot"><transform name="to_world"><lookat origin="0.6, 2.3, 0.8" target="-0.8, 0.6, -2.5" up="0, 1, 0"/></transform>
        <rgb name="intensity" value="40, 34, 26"/><float name="cutoff_angle" value="28"/><float name="beam_width" value="20"/></emitter>
</scene>
"""


def spot_room() -> None:
    for name in ("spot_room", "spot_room_fixed"):
        _write(os.path.join(HERE, f"{name}.xml"), SPOT_ROOM)
        _boxes(name, [[-0.8, 1.0, 1.6], [0.8, 1.6, 2.2]], [[-0.8, 0.2, -1.8], [0.8, 1.2, -0.6]], [50, 70])


def _boxes(name: str, camera_box, target_box, fov_range, light_box=None, portals=None) -> None:
    boxes = {"camera_box": camera_box, "target_box": target_box, "fov_range": fov_range,
             **({"portals": portals} if portals else {})}
    _write(os.path.join(HERE, f"{name}.boxes.json"),
           json.dumps(boxes if light_box is None else {"light_box": light_box, **boxes}, indent=1) + "\n")


def _write(path: str, text: str) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)


if __name__ == "__main__":
    cornell_mm()
    window_env()
    two_area()
    spot_room()
