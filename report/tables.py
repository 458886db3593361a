"""Tables: the one Markdown table writer, number formats for its cells, and the CSV writer of row
dicts (every file written atomically)."""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Sequence

import numpy as np

from frames.atomic import write_atomic


def sig(x, nd: int = 4) -> str:
    """A cell: '-' for None, yes/no for bools, integers as they are, floats with ``nd`` significant
    digits (scientific below 10^(1-nd) or from 1e5 on)."""
    if x is None:
        return "-"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if not np.isfinite(x):
        return str(x)
    if x != 0 and (abs(x) < 10 ** (-nd + 1) or abs(x) >= 1e5):
        return f"{x:.{max(nd - 1, 1)}e}"
    return f"{x:.{nd}g}"


def opt(v, fmt: str = "{:.2f}") -> str:
    """``fmt`` of a value, '-' for None."""
    return "-" if v is None else fmt.format(v)


def median_range(s: dict, scale: float = 1.0, nd: int = 3) -> str:
    """'median (min-max)' of a summary dict, each scaled by ``scale``."""
    return f"{sig(s['median'] * scale, nd)} ({sig(s['min'] * scale, nd)}-{sig(s['max'] * scale, nd)})"


def markdown_table(head: Sequence[str], rows: Sequence[Sequence]) -> str:
    """A Markdown table: header line, '|---|' separator, one line per row (cells as str)."""
    lines = ["| " + " | ".join(str(h) for h in head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def write_csv(path: str | Path, rows: Sequence[dict], columns: Sequence[str] | None = None) -> Path:
    """Row dicts as CSV, atomically: ``columns`` (default: every key, in first-seen order) as the
    header, None and missing cells empty, keys outside ``columns`` left out."""
    path = Path(path)
    cols = list(columns) if columns is not None else list(dict.fromkeys(k for r in rows for k in r))

    def _write(tmp):
        with open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
            w.writeheader()
            for r in rows:
                w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in cols})

    write_atomic(path, _write, suffix=".csv")
    return path
