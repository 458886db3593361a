"""Gather runs into one results table and draw the speed-accuracy figures.

``python -m experiments.gather DIR_OR_GLOB [...] [out=results.csv] [figures=DIR] [evaluate=true] [eval.KEY=..]``
collects every run record found under the given directories (or files, or globs) into one table,
one row per record, with the run's resolved config flattened into dotted columns (``model.hidden``,
``partition.error_threshold``, ``train.optimizer``, ...; lists as compact JSON such as ``[20,10]``)
beside its metrics, and writes the table (``.csv`` or ``.json`` by ``out``'s suffix) and PNG figures.

``python -m experiments.gather sweep=NAME [-- OVERRIDES]`` is the one command for a sweep: it launches
the Hydra multirun ``configs/sweep/NAME.yaml`` (``experiments.train_rrf``, or
``experiments.bench_reproject`` for the ``bframes*`` sweeps; OVERRIDES after ``--`` go to it, e.g.
``-- hydra/launcher=local scene=cornell_glossy``), evaluates every trained model on a frame (below),
and writes ``results.csv`` and ``figures/`` into the sweep directory.

Records recognised (``kind`` column):
- ``train``: ``metrics.json`` of ``experiments.train_rrf`` (and ``eval_frame.json`` beside it, below);
  also the training budgets inside ``experiments.bench_rrf`` results.
- ``render``: ``FILE.exr.json`` of ``experiments.render_rrf`` (stage ms, one row per frame).
- ``interpolate``: ``interpolate.json`` of ``experiments.interpolate`` (one row per B-frame).
- ``stage``, ``rrf_frame``, ``path_tracer``, ``rates``: ``experiments.bench_rrf`` ``results.json``.
- ``bframe``, ``bframe_ablation``, ``bframe_timing``: ``experiments.bench_reproject`` ``results.json``.
- ``scaling``: ``experiments.bench_scaling`` ``results.json`` (one row per measured point, with the
  fitted log-log exponent of its series).
- ``path_tracer``: this module's path-tracing ladder (``_eval/path_tracer_*.json``).

Common columns, whatever the source: ``kind``, ``source`` (the file), ``run`` (its directory),
``scene``, ``label``; ``frame_ms`` / ``frame_ms_min`` / ``frame_ms_max`` (time per frame: an RRF frame,
a path-traced frame, a B-frame), ``relmse``, ``flip``, ``psnr`` (the frame against a reference),
``model_bytes``, ``num_partitions``, ``train_s``, ``val_relmse_indirect``.

Evaluation (``evaluate=true``; on for ``sweep=``): for each trained run without ``eval_frame.json``,
render the scene's default view with the run's model (``eval.width`` x ``eval.height``, default light)
and score it against a path-traced reference of ``eval.spp`` spp (relMSE, FLIP, PSNR); per scene, the
same frame path traced at each spp of ``eval.ladder`` (same metrics) for the baseline curve. All of a
scene's RRF runs and path tracer rungs are timed together: one warm-up each, then ``eval.repeats``
rounds of every task in a rotated order (median/min/max per stage), so the load of other processes
falls on all alike. The reference is cached under ``<first directory>/_eval/``, beside the ladder.

The figures (also drawn by ``experiments/analysis.py``, the notebook): per scene, error (relMSE, FLIP)
against time per frame with the Pareto front of the RRF settings and the path tracer's curve; model
size and training time against error; B-frame PSNR against ms with the baselines; the cost scaling
curves with their fitted exponents; B-frame settings as time per displayed frame against error beside
the RRF and path tracing (``bench.reproject.trade``: ``bframe_trade.png`` and ``.md``).

The library behind it: ``bench.results`` (records, table), ``bench.results_plots`` (figures),
``bench.sweeps`` (sweep command line, evaluation).
"""
from __future__ import annotations

import glob
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Sequence

from bench.reproject.trade import draw_trade
from bench.results import find_records, gather, write_table
from bench.results_plots import draw_figures
from bench.sweeps import ROOT, evaluate_runs, parse_int_list, sweep_command

#: option -> (default, one-line description): ``gather --help`` prints them.
OPTION_HELP = {
    "out": (None, "table path (.csv or .json); default: <first dir>/results.csv"),
    "figures": (None, "figure directory; default: <table dir>/figures; none: no figures"),
    "evaluate": (None, "true | false: render and score every trained run (default: true with sweep=, else false)"),
    "sweep": (None, "a configs/sweep/*.yaml name: run that multirun first"),
    "eval.width": ("96", "evaluation frame width, pixels"),
    "eval.height": ("96", "evaluation frame height, pixels"),
    "eval.spp": ("1024", "samples per pixel of the evaluation reference"),
    "eval.ladder": ("[1,2,4,8,16,32]", "spp of the path tracer's baseline curve"),
    "eval.repeats": ("7", "timed rounds of every evaluation task"),
    "eval.seed": ("7", "seed of the evaluation reference"),
    "eval.backend": ("auto", "Mitsuba variant of the evaluation"),
}
OPTIONS = {k: v for k, (v, _) in OPTION_HELP.items()}


def usage() -> str:
    """What ``gather --help`` prints: the module docstring's opening and the options."""
    opening = (__doc__ or "").split("\n\n")[:3]
    lines = [" ".join(p.split()).replace("``", "") for p in opening]
    lines = [ln for p in lines for ln in textwrap.wrap(p, 100) + [""]]
    lines.append("options (KEY=VALUE):")
    lines += [f"  {k} = {'(none)' if v is None else v}  {h}" for k, (v, h) in OPTION_HELP.items()]
    return "\n".join(lines)


def parse_args(argv: Sequence[str]) -> tuple[list[str], dict, list[str]]:
    """(paths, options, overrides after --) from ``PATH... key=value... [-- OVERRIDES]``."""
    argv = list(argv)
    extra = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1:]
    paths, opts = [], dict(OPTIONS)
    for a in argv:
        k, eq, v = a.partition("=")
        if eq and k in OPTIONS:
            opts[k] = v
        elif eq and not Path(a).exists():
            raise ValueError(f"unknown option {k!r}; options: {', '.join(OPTIONS)} (and paths)")
        else:
            paths.append(a)
    for k in ("eval.width", "eval.height", "eval.spp", "eval.repeats", "eval.seed"):
        try:
            if int(opts[k]) < 1 and k != "eval.seed":
                raise ValueError
        except ValueError:
            raise ValueError(f"{k} must be a positive integer, got {opts[k]!r}") from None
    try:
        if not parse_int_list(opts["eval.ladder"]) or min(parse_int_list(opts["eval.ladder"])) < 1:
            raise ValueError
    except ValueError:
        raise ValueError(f"eval.ladder must be a list of positive spp such as [1,2,4], got {opts['eval.ladder']!r}") from None
    for k in ("evaluate",):
        if opts[k] is not None and opts[k].lower() not in ("true", "false"):
            raise ValueError(f"{k} must be true or false, got {opts[k]!r}")
    return paths, opts, extra


def run(argv: Sequence[str], log=print) -> dict:
    """The command (see the module doc); returns {table, rows, figures, evaluated}."""
    paths, opts, extra = parse_args(argv)
    if opts["sweep"]:
        cmd, sweep_dir = sweep_command(opts["sweep"], extra)
        log("[gather] " + " ".join(cmd[1:]))
        proc = subprocess.run(cmd, cwd=ROOT)
        if proc.returncode != 0:
            raise RuntimeError(f"the sweep exited with status {proc.returncode}: {' '.join(cmd[1:])}")
        paths = [str(sweep_dir)] + paths
        if opts["evaluate"] is None:
            opts["evaluate"] = "true"
    elif extra:
        raise ValueError("overrides after -- only go with sweep=NAME")
    if not paths:
        raise ValueError("give run directories (or files, globs) to gather, or sweep=NAME")
    first = Path(glob.glob(paths[0])[0] if glob.glob(paths[0]) else paths[0])
    base = first if first.is_dir() else first.parent
    evaluated = 0
    if (opts["evaluate"] or "false").lower() == "true":
        run_dirs = [p.parent for p in find_records(paths) if p.name == "metrics.json"]
        evaluated = evaluate_runs(run_dirs, base / "_eval", opts, log)
    rows = gather(paths)
    if not rows:
        raise ValueError(f"no run records under {', '.join(paths)}")
    table = write_table(opts["out"] or base / "results.csv", rows)
    files = {}
    if opts["figures"] is None or str(opts["figures"]).lower() != "none":
        files = draw_figures(rows, opts["figures"] or table.parent / "figures")
        files.update(draw_trade(rows, opts["figures"] or table.parent / "figures"))
    kinds = {k: sum(r.get("kind") == k for r in rows) for k in dict.fromkeys(r.get("kind") for r in rows)}
    log(f"[gather] {len(rows)} rows ({', '.join(f'{v} {k}' for k, v in kinds.items())}) -> {table}; "
        f"{len(files)} figures" + (f" in {Path(next(iter(files.values()))).parent}" if files else ""))
    return {"table": str(table), "rows": rows, "figures": files, "evaluated": evaluated}


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if any(a in ("-h", "--help") for a in argv[:argv.index("--") if "--" in argv else len(argv)]):
        print(usage())
        return 0
    try:
        run(argv)
    except (ValueError, FileNotFoundError, RuntimeError, KeyError) as exc:
        print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
