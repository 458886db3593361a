"""Progress of a long stage, readable on a terminal and in a log file alike.

``progress(total, desc, unit, enabled)`` gives a bar with ``update(k)``, ``update_to(n, **postfix)`` and
``close()`` (also a context manager). Where stderr is a terminal it is a tqdm bar; otherwise it writes
plain lines, no carriage returns: one when the stage starts, one each time it passes another tenth of
its total, one when it ends (at most 12 lines a stage). Disabled (``enabled=False``, or a command's
``progress=false``, which sets the process default: ``set_enabled``) it writes nothing.
"""
from __future__ import annotations

import sys
import time

STEPS = 10  # plain output: one line per tenth of the total
_enabled = True


def set_enabled(on: bool) -> None:
    """The process default: False silences every bar (a command's ``progress=false``)."""
    global _enabled
    _enabled = bool(on)


def progress(total: int, desc: str, unit: str = "it", enabled: bool = True, stream=None):
    """A bar for ``total`` units of work (see the module doc); ``stream`` defaults to stderr."""
    if not (enabled and _enabled):
        return Silent()
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    if isatty is not None and isatty():
        return TqdmBar(total, desc, unit, stream)
    return PlainLines(total, desc, unit, stream)


def _postfix(values: dict) -> str:
    return (" (" + ", ".join(f"{k} {v}" for k, v in values.items()) + ")") if values else ""


class Silent:
    """No output."""

    n = 0

    def update(self, k: float = 1) -> None:
        self.n += k

    def update_to(self, n: float, **postfix) -> None:
        self.n = n

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class PlainLines(Silent):
    """Whole lines: the start, every tenth of the total passed, the end."""

    def __init__(self, total: int, desc: str, unit: str, stream):
        self.total, self.desc, self.unit, self.stream = max(0, int(total)), desc, unit, stream
        self.n, self._step, self._t0, self._closed, self._postfix = 0, 0, time.perf_counter(), False, {}
        self._write(f"{desc}: started, {self.total} {unit}")

    def _write(self, line: str) -> None:
        self.stream.write(line + "\n")
        self.stream.flush()

    def update_to(self, n: float, **postfix) -> None:
        self.n, self._postfix = n, postfix or self._postfix
        step = int(STEPS * min(n, self.total) / self.total) if self.total else 0
        if step > self._step and n < self.total:
            self._step = step
            pct = int(100 * n / self.total)
            self._write(f"{self.desc}: {pct} % ({_num(n)}/{self.total} {self.unit}){_postfix(postfix)}")

    def update(self, k: float = 1) -> None:
        self.update_to(self.n + k)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._write(f"{self.desc}: done, {_num(self.n)}/{self.total} {self.unit} in "
                        f"{time.perf_counter() - self._t0:.1f} s{_postfix(self._postfix)}")


class TqdmBar(Silent):
    """A tqdm bar on the terminal."""

    def __init__(self, total: int, desc: str, unit: str, stream):
        from tqdm import tqdm

        self._bar = tqdm(total=total, desc=desc, unit=unit, file=stream)

    @property
    def n(self):
        return self._bar.n

    def update(self, k: float = 1) -> None:
        self._bar.update(k)

    def update_to(self, n: float, **postfix) -> None:
        self._bar.n = n
        if postfix:
            self._bar.set_postfix(refresh=False, **postfix)
        self._bar.refresh()

    def close(self) -> None:
        self._bar.close()


def _num(n: float) -> str:
    return str(int(n)) if float(n).is_integer() else f"{n:.1f}"


def track(items, desc: str, unit: str = "it", enabled: bool = True):
    """Iterate ``items`` (a sized collection) with a ``progress`` bar over them."""
    with progress(len(items), desc, unit, enabled) as bar:
        for item in items:
            yield item
            bar.update(1)
