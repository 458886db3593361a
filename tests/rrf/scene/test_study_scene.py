"""The held-out study (tests/data/scenes/study/make_study.py): the generator is deterministic, its full
size has the counts the docs give, and its reduced size (``SMALL``) loads as a user's XML scene: one
object per shape, the sidecar's boxes inside the room, the light box 0.2 m clear of every surface,
and a closed room (no pixel-centre ray from the camera box leaves it; without its ceiling, some do)."""
from __future__ import annotations

import importlib.util
import json
import sys

import numpy as np
import pytest

from rrf.scene.camera import make_camera
from rrf.scene.leaks import count_leaks, seam_points
from rrf.scene.load import load_scene
from rrf.scene.sidecar import read_boxes_sidecar
from tests.paths import REPO

STUDY = REPO / "tests" / "data" / "scenes" / "study"


def _generator():
    spec = importlib.util.spec_from_file_location("make_study", STUDY / "make_study.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclass looks its module up
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def gen():
    return _generator()


@pytest.fixture(scope="module")
def small(gen, tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    return out, gen.write(out, gen.SMALL)


def _files(folder) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_generator_is_deterministic(gen, small, tmp_path):
    again = gen.write(tmp_path, gen.SMALL)
    first, second = _files(small[0]), _files(tmp_path)
    assert again == small[1] and list(first) == list(second)
    assert all(first[k] == second[k] for k in first), [k for k in first if first[k] != second[k]]


def test_full_size_counts(gen):
    """The full scene as the docs describe it: >= 150 shapes, hundreds of books and leaves."""
    shapes, counts = gen.shapes_of(gen.StudyParams())
    assert counts["shapes"] == len(shapes) >= 150
    assert counts["books"] >= 500 and counts["leaves"] >= 400 and counts["bookcases"] == 6
    mats = {m for _, m in shapes.values()}
    assert {"copper", "chrome", "aluminium", "glaze", "leaf"} <= mats


def _box_gap(a, b) -> float:
    """Distance between two axis-aligned boxes (2, 3); 0 where they overlap."""
    d = np.maximum(0.0, np.maximum(a[0] - b[1], b[0] - a[1]))
    return float(np.linalg.norm(d))


def test_boxes_inside_the_room_and_light_clear(gen):
    room = np.asarray(gen.ROOM)
    shapes, _ = gen.shapes_of(gen.StudyParams())
    light = np.asarray(gen.BOXES["light_box"])
    for name in ("light_box", "camera_box", "target_box"):
        b = np.asarray(gen.BOXES[name])
        assert (b[0] < b[1]).all() and (b[0] > room[0]).all() and (b[1] < room[1]).all(), name
    assert ((light[0] <= gen.LIGHT["position"]) & (gen.LIGHT["position"] <= light[1])).all()
    for sid, (m, _) in shapes.items():
        bb = np.stack([m.positions.min(0), m.positions.max(0)])
        assert _box_gap(bb, light) >= 0.2, sid
        if not sid.startswith(("wall", "floor", "ceiling")):  # furniture stands inside the room
            assert (bb[0] >= room[0] - 1e-9).all() and (bb[1] <= room[1] + 1e-9).all(), sid


def test_small_scene_loads_with_its_sidecar(gen, small):
    out, counts = small
    xml = str(out / "study.xml")
    boxes = read_boxes_sidecar(xml)
    assert boxes["light_box"] == gen.BOXES["light_box"] and boxes["fov_range"] == gen.BOXES["fov_range"]
    sc = load_scene("xml", xml)
    assert len(sc.object_ids) == counts["shapes"] == json.loads((out / "study.json").read_text())["shapes"]
    assert {"chair-a", "ceiling", "leaves-0", "vase"} <= set(sc.object_ids)
    assert json.loads((out / "study.movable.json").read_text())["object"] == "chair-a"


def _seam_cameras(gen, count: int, seed: int) -> list:
    """33x33 cameras in the camera box, each centre ray through a point where two or three of the
    room's walls meet (the back, side, floor and ceiling edges and corners)."""
    rng = np.random.default_rng(seed)
    cb = np.asarray(gen.BOXES["camera_box"])
    targets = seam_points(rng, count, box=np.asarray(gen.ROOM), open_face=(2, 1))
    return [make_camera(rng.uniform(cb[0], cb[1]), t, (0.0, 1.0, 0.0), 60.0, 33, 33) for t in targets]


def test_small_scene_room_is_closed(gen, small, tmp_path):
    out, _ = small
    cams = _seam_cameras(gen, 24, seed=3)
    room = np.asarray(gen.ROOM)
    closed = count_leaks(load_scene("xml", str(out / "study.xml")), cams, box=room, open_face=(2, 1))
    assert closed["leaks"] == 0, closed["per_camera"]
    assert closed["inside_pixels"] == 24 * 33 * 33
    text = (out / "study.xml").read_text().replace('value="meshes/', f'value="{out}/meshes/')
    text = text.replace('value="textures/', f'value="{out}/textures/')
    open_xml = tmp_path / "study_open.xml"
    open_xml.write_text("\n".join(ln for ln in text.splitlines() if 'id="ceiling"' not in ln))
    (tmp_path / "study_open.boxes.json").write_text((out / "study.boxes.json").read_text())
    opened = count_leaks(load_scene("xml", str(open_xml)), cams, box=room, open_face=(2, 1))
    assert opened["leaks"] > 0  # the check has power: rays toward the ceiling's edges leave the room
