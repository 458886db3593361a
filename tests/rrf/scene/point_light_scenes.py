"""The several-point-lights test scene's light box and loader, shared by the point-light tests (the
scene itself: the ``two_point`` fixture of conftest.py)."""
from __future__ import annotations

import pytest

BOX = [[200, 400, 200], [356, 480, 360]]  # cornell_mm_two_point's shared light box (its sidecar's)


def load_points(mi, path, **kw):
    """load_scene of an XML scene with several point lights (skipped in a scalar Mitsuba variant)."""
    from rrf.scene.load import load_scene

    if not mi.variant().startswith("llvm"):
        pytest.skip("several point lights are tested in a vectorised Mitsuba variant")
    return load_scene("xml", str(path), **kw)


def copy_without_sidecar(tmp_path, two_point, name="bare.xml", text=None):
    """The two-point scene (or ``text``) written to ``tmp_path`` without its boxes sidecar, its meshes
    linked beside it."""
    if not (tmp_path / "meshes").exists():
        (tmp_path / "meshes").symlink_to(two_point.parent / "cornell_mm_meshes")
    xml = tmp_path / name
    xml.write_text((text or two_point.read_text()).replace("cornell_mm_meshes/", "meshes/"))
    return xml


def one_line(exc) -> str:
    """The message of a raised exception (pytest's ExceptionInfo), checked to be one line."""
    msg = str(exc.value)
    assert msg and "\n" not in msg
    return msg
