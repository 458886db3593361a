"""Paths the tests share: the repository root, its configs and the fixture folder ``tests/data``."""
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CONFIG_DIR = REPO / "configs"
DATA_DIR = REPO / "tests" / "data"
