"""glibc malloc settings under which XLA's CPU programs reuse their memory instead of faulting it in again.

XLA's CPU runtime allocates a program call's temporaries as large blocks (tens of MB for a 512x512
B-frame). glibc serves blocks above its mmap threshold (dynamic, at most 32 MB; ``mallopt`` cannot set
it higher) with a fresh ``mmap`` and unmaps them on free, so every call faults every 4 KiB page in
again. ``TUNABLES`` (mmap threshold 1 GiB, top pad 256 MiB) let the heap serve those blocks; both are
needed, and they can only be set at process start. The cost: freed memory stays with the process (its
resident size stays near its peak).

glibc reads tunables once, at process start, so a command applies them by starting itself again
(``restart_with_tunables``): ``python -m experiments.<command>`` restarts while its package is
imported, before anything heavy is, and ``experiments.common.entry`` once more for a command started
another way. A notebook or script gets them from its environment:
``GLIBC_TUNABLES=glibc.malloc.mmap_threshold=1073741824:glibc.malloc.top_pad=268435456 jupyter lab``.
``RRF_MALLOC_TUNABLES=0`` in the environment keeps glibc's defaults (for A/B timing).
"""
from __future__ import annotations

import os
import sys

#: The settings (bytes): blocks below 1 GiB come from the heap, which grows and shrinks in 256 MiB steps.
TUNABLES = {"glibc.malloc.mmap_threshold": 1 << 30, "glibc.malloc.top_pad": 1 << 28}
#: Set in the restarted process, so it never restarts twice.
MARK = "RRF_MALLOC_TUNED"
OPT_OUT = "RRF_MALLOC_TUNABLES"


def merged_tunables(current: str | None) -> str:
    """``GLIBC_TUNABLES`` with ``TUNABLES`` added; the user's own value of any of them is kept."""
    items = [t for t in (current or "").split(":") if t]
    have = {t.split("=", 1)[0] for t in items}
    return ":".join(items + [f"{k}={v}" for k, v in TUNABLES.items() if k not in have])


def active(environ=None) -> bool:
    """Whether this process started with every key of ``TUNABLES`` set in ``GLIBC_TUNABLES``."""
    env = os.environ if environ is None else environ
    have = {t.split("=", 1)[0] for t in env.get("GLIBC_TUNABLES", "").split(":") if t}
    return set(TUNABLES) <= have


def started_as_command(orig_argv, package: str = "experiments") -> bool:
    """Whether the interpreter's command line (``sys.orig_argv``) runs a module of ``package`` (``-m package.x``)."""
    return list(orig_argv[1:2]) == ["-m"] and len(orig_argv) > 2 and str(orig_argv[2]).startswith(package + ".")


def restart_with_tunables() -> None:
    """Replace this process by itself started with ``TUNABLES`` (same interpreter, arguments and
    environment otherwise); returns without doing anything where they are already active, after one
    restart, off Linux, or with ``RRF_MALLOC_TUNABLES=0``."""
    if (os.environ.get(OPT_OUT) == "0" or os.environ.get(MARK) == "1" or active()
            or not sys.platform.startswith("linux") or not getattr(sys, "orig_argv", None) or not sys.executable):
        return
    env = dict(os.environ)
    env["GLIBC_TUNABLES"] = merged_tunables(env.get("GLIBC_TUNABLES"))
    env[MARK] = "1"
    sys.stdout.flush()
    sys.stderr.flush()
    os.execve(sys.executable, [sys.executable, *sys.orig_argv[1:]], env)
