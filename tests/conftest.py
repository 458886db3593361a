"""Shared fixtures of the foundation tests: one Mitsuba initialisation per session, cached scenes,
tiny cameras, and the fixture folder ``tests/data``."""
from __future__ import annotations

from pathlib import Path

import pytest

from tests.paths import DATA_DIR  # noqa: E402,F401  (the fixture folder)


@pytest.fixture(scope="session")
def mi():
    """The mitsuba module, initialised once (LLVM when a libLLVM >= 16 exists, else scalar)."""
    from rrf.scene.backend import init_mitsuba, mitsuba_module

    init_mitsuba()
    return mitsuba_module()


@pytest.fixture(scope="session")
def scenes(mi):
    """``scenes(name)``: a session-cached built-in LoadedScene, handed out with its light and objects
    back at the scene's defaults (library calls such as training-data generation leave the light where
    their last view put it), so a test's result does not depend on which tests ran before it."""
    from rrf.scene.load import load_scene

    cache: dict = {}

    def get(name: str):
        if name not in cache:
            cache[name] = load_scene(name)
        sc = cache[name]
        sc.set_light(sc.defaults.light, sc.defaults.light_intensity)
        sc.reset_poses()
        return sc

    return get


@pytest.fixture(scope="session")
def tiny_camera():
    """``tiny_camera(origin, target, up, fov, width, height)`` with 24x20 defaults (non-square)."""
    from rrf.scene.camera import make_camera

    def make(origin=(0.0, 0.0, 3.9), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=39.3077, width=24, height=20):
        return make_camera(origin, target, up, fov, width, height)

    return make


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return DATA_DIR
