"""Commands run as a user runs them, at the smallest training that still makes a model (a few seconds):
shared by the tests of scenes lit by their own lights."""
from __future__ import annotations

import os
import subprocess
import sys

from tests.paths import REPO

TINY = ["preset=debug", "data.width=16", "data.height=16", "data.spp=8", "data.train_lights=3",
        "data.train_cameras=1", "data.val_lights=1", "data.val_cameras=1", "data.test_lights=1",
        "data.test_cameras=1", "model.hidden=[4]", "train.iterations=5", "partition.max_leaves=2",
        "partition.max_depth=1"]


def run_command(module: str, *args, cwd):
    """``python -m experiments.MODULE ARGS`` in ``cwd`` with this checkout first on the path."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, "-m", f"experiments.{module}", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)
