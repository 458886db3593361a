"""Run records into one results table: find the records a command wrote, normalise each kind into
rows (one per record: ``kind``, ``source``, ``run``, ``scene``, ``label``, common metric columns and
the run's resolved config as dotted columns), write / read the table (CSV or JSON) and select from
it. The command is ``python -m experiments.gather``; its module doc lists the record kinds and
columns. Figures of a table: ``bench.results_plots``; evaluation of sweep runs: ``bench.sweeps``.
"""
from __future__ import annotations

import csv
import glob
import json
import math
import os
import re
import statistics
from pathlib import Path
from typing import Iterable, Sequence

from report.summary import num, triple
from report.tables import markdown_table, write_csv
from frames.atomic import write_json_atomic

STAGES = ("gbuffer", "direct", "traversal", "rrf", "total")
RECORD_FILES = ("metrics.json", "interpolate.json", "results.json", "eval_frame.json")
SKIP_DIRS = {".hydra", ".submitit", "frames", "plots", "figures", "glossy", "__pycache__"}
TRAIN_SKIP = {"fit_report", "versions", "config", "attributes", "samples", "views", "hidden", "spp", "seed"}


# ----------------------------------------------------------------------------------------- values
def _scalar(v):
    """A table cell: numbers, strings, bools and None as they are; lists and dicts as compact JSON."""
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v, separators=(",", ":"), default=str)
    try:  # numpy scalars
        return v.item()
    except AttributeError:
        return str(v)


def flatten(d: dict, prefix: str = "", skip: Iterable[str] = ()) -> dict:
    """{"a": {"b": 1, "c": [1, 2]}} -> {"a.b": 1, "a.c": "[1,2]"} (lists stay one cell)."""
    out = {}
    skip = set(skip)
    for k, v in (d or {}).items():
        if k in skip:
            continue
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(flatten(v, key + "."))
        else:
            out[key] = _scalar(v)
    return out


def config_columns(config: dict | None) -> dict:
    """Dotted config keys of a resolved run config (Hydra's own section left out)."""
    return flatten({k: v for k, v in (config or {}).items() if k != "hydra"})


def parse_cell(s):
    """CSV cell back to a value: '' -> None, numbers, true/false; other strings as they are."""
    if s is None or s == "":
        return None
    if s in ("True", "true"):
        return True
    if s in ("False", "false"):
        return False
    try:
        return int(s)
    except ValueError:
        pass
    try:
        return float(s)
    except ValueError:
        return s


def hidden_label(v) -> str:
    """'[20,10]' or [20, 10] -> '20-10'."""
    if isinstance(v, str):
        try:
            v = json.loads(v)
        except ValueError:
            return v
    if isinstance(v, (list, tuple)):
        return "-".join(str(int(u)) for u in v)
    return str(v)


def _load_json(path: Path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def _overrides(run_dir: Path) -> str | None:
    p = run_dir / ".hydra" / "overrides.yaml"
    if not p.is_file():
        return None
    try:
        from omegaconf import OmegaConf

        return " ".join(str(x) for x in OmegaConf.load(p))
    except Exception:
        return None


def _run_config(run_dir: Path, rec: dict) -> dict:
    if isinstance(rec.get("config"), dict):
        return rec["config"]
    for p in (run_dir / "config.yaml", run_dir / ".hydra" / "config.yaml"):
        if p.is_file():
            try:
                from omegaconf import OmegaConf

                return OmegaConf.to_container(OmegaConf.load(p), resolve=False)
            except Exception:
                pass
    return {}


def _merge(metrics: dict, config: dict) -> dict:
    """Metric columns first; a metric named like a config key (with another value) becomes metric.KEY."""
    row = dict(metrics)
    for k, v in config.items():
        if k in row and row[k] != v:
            row[f"metric.{k}"] = row.pop(k)
        row[k] = v
    return row


# ------------------------------------------------------------------------------------ normalisers
def rows_train(path: Path, rec: dict) -> list[dict]:
    run_dir = path.parent
    m = {k: _scalar(v) for k, v in rec.items() if k not in TRAIN_SKIP and not isinstance(v, dict)}
    m["hidden"] = hidden_label(rec.get("hidden"))
    m["attributes"] = ",".join(rec.get("attributes") or [])
    m["data_spp"] = rec.get("spp")
    for split, v in (rec.get("samples") or {}).items():
        m[f"samples_{split}"] = v
    fr = rec.get("fit_report") or {}
    m["rounds"] = len(fr.get("rounds") or [])
    m["passed"] = fr.get("passed")
    ev = _load_json(run_dir / "eval_frame.json")
    if isinstance(ev, dict):
        m.update({k: _scalar(v) for k, v in ev.items() if not isinstance(v, dict) and k not in ("scene",)})
        for s in STAGES:
            med, lo, hi = triple((ev.get("stages_ms") or {}).get(s))
            m[f"{s}_ms"] = med
    m.update(kind="train", source=str(path), run=str(run_dir), overrides=_overrides(run_dir))
    m["label"] = f"{m['hidden']} {rec.get('optimizer', '')} L={rec.get('num_partitions')}"
    return [_merge(m, config_columns(_run_config(run_dir, rec)))]


def rows_render(path: Path, rec: dict) -> list[dict]:
    m = {f"{s}_ms": num(rec.get(s)) for s in STAGES}
    st = rec.get("stats_ms") or {}
    med, lo, hi = triple(st.get("total", rec.get("total")))
    m.update(frame_ms=med, frame_ms_min=lo, frame_ms_max=hi)
    for k in ("width", "height", "num_lights", "num_partitions", "model_bytes", "repeats", "backend"):
        m[k] = rec.get(k)
    cfg = rec.get("config") or {}
    m.update(kind="render", source=str(path), run=str(path.parent), scene=(cfg.get("scene") or {}).get("name"),
             label=path.name[: -len(".json")])
    return [_merge(m, config_columns(cfg))]


def rows_interpolate(path: Path, rec: dict) -> list[dict]:
    base = {"kind": "interpolate", "source": str(path), "run": str(path.parent), "n": rec.get("n"),
            "width": rec.get("width"), "height": rec.get("height"), "method": "bidirectional",
            "overrides": _overrides(path.parent)}
    base.update(flatten(rec.get("params") or {}, "reproject."))
    cfg = config_columns(_run_config(path.parent, rec)) if (path.parent / ".hydra").is_dir() else {}
    out = []
    for f in rec.get("frames") or []:
        r = dict(base, k=f.get("k"), alpha=f.get("alpha"), ms=f.get("ms"), frame_ms=f.get("ms"),
                 fail_fraction=f.get("fail_fraction"))
        out.append(_merge(r, {k: v for k, v in cfg.items() if k not in r}))
    return out


def rows_bench_rrf(path: Path, rec: dict) -> list[dict]:
    cfg = config_columns(rec.get("config"))
    src = {"source": str(path), "run": str(path.parent)}
    out = []
    for scene, s in (rec.get("scenes") or {}).items():
        for budget, t in (s.get("training") or {}).items():
            r = {k: _scalar(v) for k, v in t.items() if not isinstance(v, dict)}
            r["hidden"] = hidden_label(t.get("hidden"))
            r["attributes"] = ",".join(t.get("attributes") or [])
            r["data_spp"] = r.pop("spp", None)
            out.append(dict(r, kind="train", scene=scene, budget=budget, label=f"bench_rrf {budget}", **src))
        st = s.get("stages") or {}
        for stage, v in (st.get("ms") or {}).items():
            med, lo, hi = triple(v)
            out.append(dict(kind="stage", scene=scene, stage=stage, ms=med, ms_min=lo, ms_max=hi,
                            width=st.get("width"), height=st.get("height"), model_bytes=st.get("model_bytes"),
                            num_partitions=st.get("num_partitions"), repeats=st.get("repeats"), **src))
        eq = s.get("equal_quality") or {}
        if eq:
            med, lo, hi = triple(eq.get("rrf_total_ms"))
            out.append(dict(kind="rrf_frame", scene=scene, frame_ms=med, frame_ms_min=lo, frame_ms_max=hi,
                            relmse=eq.get("rrf_relmse"), psnr=eq.get("rrf_psnr"), flip=eq.get("rrf_flip"),
                            width=eq.get("width"), height=eq.get("height"), reference_spp=eq.get("reference_spp"),
                            model_bytes=s.get("model_bytes"), num_partitions=s.get("num_partitions"),
                            label="RRF (bench_rrf)", **src))
            for rung in eq.get("ladder") or []:
                med, lo, hi = triple(rung.get("seconds"))
                out.append(dict(kind="path_tracer", scene=scene, pt_spp=rung.get("spp"), frame_ms=1e3 * med,
                                frame_ms_min=1e3 * lo, frame_ms_max=1e3 * hi, relmse=rung.get("relmse"),
                                psnr=rung.get("psnr"), flip=rung.get("flip"), width=eq.get("width"),
                                height=eq.get("height"), reference_spp=eq.get("reference_spp"),
                                label=f"path tracer {rung.get('spp')} spp", **src))
        rates = s.get("rates") or {}
        if rates:
            r = {"kind": "rates", "scene": scene, **src}
            r.update({k: v for k, v in flatten(rates).items() if k.endswith(("median", "gflops", "fraction", "flops",
                                                                              "num_hits", "flops_per_sample"))
                      and not isinstance(v, str)})
            out.append(r)
    return [_merge(r, cfg) for r in out]


def rows_bench_reproject(path: Path, rec: dict) -> list[dict]:
    cfg = config_columns(rec.get("config"))
    info = rec.get("info") or {}
    src = {"source": str(path), "run": str(path.parent), "scene": info.get("scene"), "overrides": _overrides(path.parent)}
    out = []
    for kind, rows in (("bframe", rec.get("rows")), ("bframe_ablation", rec.get("ablation")),
                       ("bframe_aa", rec.get("aa_rows")), ("bframe_glossy", rec.get("glossy"))):
        for r in rows or []:
            row = {k: _scalar(v) for k, v in r.items()}
            row.update(kind=kind, frame_ms=r.get("ms"), frame_ms_min=r.get("ms_min"), frame_ms_max=r.get("ms_max"), **src)
            row["label"] = str(r.get("method", r.get("variant", kind)))
            out.append(row)
    t = rec.get("timing")
    if isinstance(t, dict):
        row = {k: _scalar(v) for k, v in t.items() if not isinstance(v, (dict, list))}
        out.append(dict(row, kind="bframe_timing", **src))
    return [_merge(r, {k: v for k, v in cfg.items() if k not in r}) for r in out]


def rows_bench_scaling(path: Path, rec: dict) -> list[dict]:
    cfg = config_columns(rec.get("config"))
    src = {"source": str(path), "run": str(path.parent), "scene": (rec.get("info") or {}).get("scene")}
    out = []
    for cost, c in (rec.get("costs") or {}).items():
        fits = c.get("fits") or {}
        for p in c.get("rows") or []:
            med, lo, hi = triple(p.get("ms"))
            series = p.get("series", "total")
            f = fits.get(series) or {}
            out.append(dict({k: _scalar(v) for k, v in p.items() if k not in ("ms",)}, kind="scaling", cost=cost,
                            x_name=c.get("x_name"), series=series, ms=med, ms_min=lo, ms_max=hi,
                            exponent=f.get("exponent"), exponent_r2=f.get("r2"), **src))
    return [_merge(r, {k: v for k, v in cfg.items() if k not in r}) for r in out]


def rows_ladder(path: Path, rec: dict) -> list[dict]:
    out = []
    for r in rec.get("rows") or []:
        med, lo, hi = triple(r.get("seconds"))
        out.append(dict(kind="path_tracer", scene=rec.get("scene"), pt_spp=r.get("spp"), frame_ms=1e3 * med,
                        frame_ms_min=1e3 * lo, frame_ms_max=1e3 * hi, relmse=r.get("relmse"), flip=r.get("flip"),
                        psnr=r.get("psnr"), width=rec.get("width"), height=rec.get("height"),
                        reference_spp=rec.get("reference_spp"), label=f"path tracer {r.get('spp')} spp",
                        source=str(path), run=str(path.parent)))
    return out


def classify(path: Path, rec) -> str | None:
    """Which normaliser reads this record (None: not a run record)."""
    if not isinstance(rec, dict):
        return None
    name = path.name
    if name == "metrics.json" and "num_partitions" in rec and "val_relmse_indirect" in rec:
        return "train"
    if name == "interpolate.json" and isinstance(rec.get("frames"), list):
        return "interpolate"
    if name.endswith(".exr.json") and "total" in rec and "rrf" in rec:
        return "render"
    if rec.get("kind") == "path_tracer_ladder":
        return "ladder"
    if rec.get("kind") == "bench_scaling" or ("costs" in rec and name == "results.json"):
        return "bench_scaling"
    if isinstance(rec.get("scenes"), dict) and "machine" in rec:
        return "bench_rrf"
    if isinstance(rec.get("rows"), list) and "cases" in rec:
        return "bench_reproject"
    return None


NORMALISERS = {"train": rows_train, "render": rows_render, "interpolate": rows_interpolate,
               "bench_rrf": rows_bench_rrf, "bench_reproject": rows_bench_reproject,
               "bench_scaling": rows_bench_scaling, "ladder": rows_ladder}


def find_records(paths: Sequence[str]) -> list[Path]:
    """Record files under the given directories / files / globs (sorted, no duplicates)."""
    found: dict[str, Path] = {}
    for p in paths:
        matches = sorted(glob.glob(str(p))) or ([] if any(c in str(p) for c in "*?[") else [str(p)])
        for m in matches:
            mp = Path(m)
            if mp.is_file():
                found[str(mp.resolve())] = mp
                continue
            if not mp.is_dir():
                raise FileNotFoundError(f"no such file or directory: {m}")
            for root, dirs, files in os.walk(mp):
                dirs[:] = sorted(d for d in dirs if d not in SKIP_DIRS)
                for f in sorted(files):
                    if f in RECORD_FILES or f.endswith(".exr.json") or (f.startswith("path_tracer_") and f.endswith(".json")):
                        fp = Path(root) / f
                        found[str(fp.resolve())] = fp
    return sorted(found.values(), key=_natural)


def _natural(p: Path):
    """Sort key: digit runs as numbers (sweep job 2 before job 10)."""
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", str(p))]


def gather(paths: Sequence[str]) -> list[dict]:
    """Rows of every run record under ``paths`` (see the module doc)."""
    rows = []
    for p in find_records(paths):
        rec = _load_json(p)
        kind = classify(p, rec)
        if kind is not None:
            rows += NORMALISERS[kind](p, rec)
    return rows


# ----------------------------------------------------------------------------------------- table
LEAD = ("kind", "scene", "label", "method", "n", "k", "hidden", "optimizer", "num_partitions", "num_params",
        "model_bytes", "frame_ms", "frame_ms_min", "frame_ms_max", "relmse", "flip", "psnr", "pt_spp",
        "val_relmse_indirect", "test_relmse_indirect", "train_s", "datagen_s", "fail_fraction", "ms", "ms_min",
        "ms_max", "cost", "series", "x_name", "x", "exponent")


def columns(rows: Sequence[dict]) -> list[str]:
    """Lead columns first, then metrics, then the dotted config keys (sorted), then provenance."""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    lead = [k for k in LEAD if k in keys]
    tail = [k for k in ("overrides", "run", "source") if k in keys]
    rest = [k for k in keys if k not in lead and k not in tail]
    metrics = [k for k in rest if "." not in k or k.startswith("metric.")]
    config = sorted(k for k in rest if k not in metrics)
    return lead + metrics + config + tail


def write_table(path: str | Path, rows: Sequence[dict]) -> Path:
    """rows -> CSV (``.csv``) or a JSON list (``.json``), atomically, in :func:`columns` order."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = columns(rows)
    if path.suffix.lower() == ".json":
        write_json_atomic(path, [{k: r.get(k) for k in cols} for r in rows])
        return path
    if path.suffix.lower() != ".csv":
        raise ValueError(f"out must end in .csv or .json, got {path}")
    return write_csv(path, rows, cols)


def read_table(path: str | Path) -> list[dict]:
    """A table written by :func:`write_table` back as rows (numbers parsed)."""
    path = Path(path)
    if path.suffix.lower() == ".json":
        return json.loads(path.read_text())
    with open(path, newline="") as fh:
        return [{k: parse_cell(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def select(rows: Sequence[dict], **eq) -> list[dict]:
    """Rows whose columns equal the given values (a tuple value: any of them)."""
    def ok(r):
        return all((r.get(k) in v) if isinstance(v, tuple) else (r.get(k) == v) for k, v in eq.items())

    return [r for r in rows if ok(r)]


# ------------------------------------------------------------------------------------ analysis
def timing_table(rows: Sequence[dict]) -> str:
    """Markdown table of per-stage frame timings (ms, median [min-max]) per scene and size, from
    ``stage`` rows (bench_rrf) or, failing those, evaluated ``train`` rows."""
    head = ["scene", "size", "partitions", "model KB", *STAGES]
    out = []
    stage_rows = select(rows, kind="stage")
    if stage_rows:
        key = lambda r: (r.get("scene"), r.get("width"), r.get("height"), r.get("source"))  # noqa: E731
        for scene, w, h, src in dict.fromkeys(key(r) for r in stage_rows):
            rs = {r["stage"]: r for r in stage_rows if key(r) == (scene, w, h, src)}
            any_r = next(iter(rs.values()))
            out.append([scene, f"{w}x{h}", any_r.get("num_partitions"), f"{num(any_r.get('model_bytes')) / 1e3:.1f}"]
                       + [f"{num(rs[s]['ms']):.1f} [{num(rs[s]['ms_min']):.1f}-{num(rs[s]['ms_max']):.1f}]" if s in rs else "-"
                          for s in STAGES])
        return markdown_table(head, out)
    for r in select(rows, kind="train"):
        if math.isfinite(num(r.get("total_ms"))):
            out.append([f"{r.get('scene')} {r.get('hidden')}", f"{r.get('eval_width')}x{r.get('eval_height')}",
                        r.get("num_partitions"), f"{num(r.get('model_bytes')) / 1e3:.1f}"]
                       + [f"{num(r.get(f'{s}_ms')):.1f}" for s in STAGES])
    return markdown_table(head, out)


def bframe_points(rows: Sequence[dict], metric: str = "psnr") -> list[dict]:
    """B-frame rows averaged per (scene, method, n, search iterations, inits): mean ``metric`` (as
    ``psnr``), median ms. ``psnr_inner`` (bench_reproject): PSNR off geometric edges and the border band."""
    rs = [r for r in rows if r.get("kind") == "bframe" and math.isfinite(num(r.get(metric))) and math.isfinite(num(r.get("ms")))]

    def key(r):
        inits = "".join(c for c, f in (("p", "reproject.init_plain"), ("d", "reproject.init_dual"), ("l", "reproject.init_latest"))
                        if r.get(f) in (True, "True", "true", None))
        it = r.get("reproject.iterations") if str(r.get("method", "")).startswith("bidirectional") else None
        return (r.get("scene"), r.get("method"), r.get("n"), it, inits if it is not None else None)

    out = []
    for k in dict.fromkeys(key(r) for r in rs):
        sel = [r for r in rs if key(r) == k]
        scene, method, n, it, inits = k
        out.append({"scene": scene, "method": method, "n": n, "iterations": it, "inits": inits,
                    "psnr": float(statistics.mean(num(r[metric]) for r in sel)),
                    "ms": float(statistics.median(num(r["ms"]) for r in sel)),
                    "fail_fraction": float(statistics.mean(num(r.get("fail_fraction"), 0.0) for r in sel)),
                    "label": method if it is None else f"{method} m={it} {inits}"})
    return out
