"""Thin Hydra entry points, one module per command (``python -m experiments.<command>``).

Started as ``python -m experiments.<command>``, the process restarts itself here, before anything heavy
is imported, with glibc's malloc tunables for XLA (frames.allocator); ``experiments.common.entry`` does the
same for a command started another way.
"""
import sys as _sys

from frames.allocator import restart_with_tunables as _restart, started_as_command as _started_as_command

if _started_as_command(_sys.orig_argv):
    _restart()
