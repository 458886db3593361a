"""The package layout's import direction (pyproject.toml [tool.importlinter]) holds."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from tests.paths import REPO

ROOT = REPO


def test_import_contracts_hold():
    exe = Path(sys.executable).parent / "lint-imports"
    r = subprocess.run([str(exe)], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "0 broken" in r.stdout
