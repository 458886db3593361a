"""Compare a frame with a reference: ``python -m experiments.compare A.exr REF.exr [out=FILE.png]``
(the same as ``a=A.exr ref=REF.exr``; a path holding ``=`` needs the ``a=`` form).

Prints relMSE, PSNR (dB) and FLIP of the whole frame (R, G, B: group ``full``) and of each channel
group both files hold (``direct``, ``indirect``), the benchmarks' own metrics (frames.metrics,
docs/design.md "Metrics"). With ``out=FILE.png`` it also writes A, REF and the per-pixel relMSE map
side by side with its colour bar (log scale, 1e-4 to 1) and ``FILE.png.json`` with the numbers. A
missing file, different frame sizes, a group in one file only, or NaN: one line ``error: ...``,
exit status 2, nothing written.
"""
from __future__ import annotations

import re
import sys

import hydra

from experiments import config as _schema  # noqa: F401  (registers the structured configs)
from experiments.common import entry, one_line_errors

#: Hydra flags followed by a value that is not a path.
_FLAGS_WITH_VALUE = {"--cfg", "-c", "--package", "-p", "--config-path", "-cp", "--config-name", "-cn",
                     "--config-dir", "-cd", "--experimental-rerun"}
_INFO_VALUES = {"all", "config", "defaults", "defaults-tree", "plugins", "searchpath"}
_PLAIN = re.compile(r"[A-Za-z0-9_./+-]+")


def _override(key: str, path: str) -> str:
    """``key=path`` as a Hydra override; quoted unless the path is plain (letters, digits, ``_./+-``)."""
    if _PLAIN.fullmatch(path):
        return f"{key}={path}"
    return f"{key}='" + path.replace("\\", "\\\\").replace("'", "\\'") + "'"


def keys_from_positional(argv: list[str]) -> list[str]:
    """The command line with its bare paths turned into keys: the first ``a=``, the second ``ref=``
    (those of the two not given as keys, in that order).

    Raises ValueError for more paths than keys left to fill."""
    out, paths, skip = [], [], False
    for i, arg in enumerate(argv):
        bare = not skip and not arg.startswith("-") and "=" not in arg
        info_value = i > 0 and argv[i - 1] in ("--info", "-i") and arg in _INFO_VALUES
        skip = arg in _FLAGS_WITH_VALUE
        if bare and not info_value:
            paths.append(arg)
        else:
            out.append(arg)
    keys = [k for k in ("a", "ref") if not any(a.startswith(f"{k}=") for a in out)]
    if len(paths) > len(keys):
        given = 2 - len(keys)
        raise ValueError(f"compare takes two frame files (A.exr REF.exr), got {len(paths) + given}: "
                         f"{' '.join(paths)}" + (" and " + ", ".join(a for a in out if a.startswith(("a=", "ref="))) if given else ""))
    return [_override(k, p) for k, p in zip(keys, paths)] + out


def run_compare(cfg) -> dict:
    """Compare ``cfg.a`` with ``cfg.ref``, print the table, and with ``cfg.out`` write the picture and
    its JSON; returns the record."""
    from experiments.common import require_output_path
    from frames.exr import RGB, read_frame, stack
    from report.compare import compare_frames, format_table
    from report.side_by_side import save_comparison

    if not cfg.a or not cfg.ref:
        raise ValueError("two frame files are needed: python -m experiments.compare A.exr REF.exr [out=FILE.png]")
    out = require_output_path(cfg.out, ".png") if cfg.out else None
    a, ref = read_frame(cfg.a), read_frame(cfg.ref)
    record = {"a": str(cfg.a), "ref": str(cfg.ref), **compare_frames(a, ref, str(cfg.a), str(cfg.ref))}
    print(f"A = {cfg.a} against REF = {cfg.ref} ({record['width']}x{record['height']})")
    print(format_table(record))
    if out is not None:
        save_comparison(out, stack(a, RGB), stack(ref, RGB), record)
        print(f"wrote {out} and {out}.json")
    return record


@hydra.main(config_path="../configs", config_name="compare", version_base=None)
@one_line_errors
def main(cfg) -> None:
    run_compare(cfg)


@one_line_errors
def _translate_argv() -> None:
    sys.argv[1:] = keys_from_positional(sys.argv[1:])


if __name__ == "__main__":
    _translate_argv()
    entry(main, "compare")
