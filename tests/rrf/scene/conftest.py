"""Fixtures of the scene-layer tests."""
from __future__ import annotations

import pytest


@pytest.fixture(scope="module")
def two_point(data_dir):
    """cornell_mm_two_point.xml: the Cornell box in millimetres lit by two point lights."""
    return data_dir / "scenes" / "lights" / "cornell_mm_two_point.xml"
