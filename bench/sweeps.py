"""Sweeps: the multirun command line of a ``configs/sweep`` file, and the evaluation of its trained
runs on one frame beside Mitsuba's path tracer (``python -m experiments.gather``'s module doc says
what is measured and written)."""
from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from report.summary import summarize
from report.timing import interleaved
from frames import metrics
from frames.atomic import write_atomic, write_json_atomic

ROOT = Path(__file__).resolve().parent.parent


def parse_int_list(s) -> list[int]:
    """[1,2,4], (1, 2, 4) or '[1,2,4]' -> [1, 2, 4]."""
    if isinstance(s, (list, tuple)):
        return [int(v) for v in s]
    s = str(s).strip().strip("[]")
    return [int(v) for v in s.split(",") if v.strip()]


def image_metrics(img, ref) -> dict:
    """relMSE, FLIP and PSNR of an image against its reference (``frames.metrics``)."""
    return {"relmse": metrics.relmse(img, ref), "flip": metrics.flip(img, ref), "psnr": metrics.psnr(img, ref)}


def sweep_command(name: str, extra: Sequence[str]) -> tuple[list[str], Path]:
    """The multirun command line of configs/sweep/NAME.yaml and its sweep directory."""
    path = ROOT / "configs" / "sweep" / f"{name}.yaml"
    if not path.is_file():
        options = sorted(p.stem for p in (ROOT / "configs" / "sweep").glob("*.yaml"))
        raise ValueError(f"unknown sweep {name!r}; choose one of {', '.join(options)}")
    module = "experiments.bench_reproject" if name.startswith("bframes") else "experiments.train_rrf"
    import yaml

    sweep_dir = ((yaml.safe_load(path.read_text()) or {}).get("hydra") or {}).get("sweep", {}).get("dir")
    for a in extra:
        if a.startswith("hydra.sweep.dir="):
            sweep_dir = a.split("=", 1)[1]
    if not sweep_dir or "${" in str(sweep_dir):
        scene = next((a.split("=", 1)[1] for a in extra if a.startswith("scene=")), "cornell_box")
        sweep_dir = str(sweep_dir or f"runs/sweeps/{name}").replace("${scene.name}", scene)
        if "${" in sweep_dir:
            raise ValueError(f"sweep {name}: cannot resolve hydra.sweep.dir {sweep_dir}; pass -- hydra.sweep.dir=DIR")
        extra = list(extra) + [f"hydra.sweep.dir={sweep_dir}"]
    return [sys.executable, "-m", module, f"+sweep={name}", *extra], Path(sweep_dir)


def evaluate_runs(run_dirs: Sequence[Path], eval_dir: Path, opts: dict, log=print) -> int:
    """Write ``eval_frame.json`` into every trained run dir lacking one, and (re)measure each scene's
    path tracer ladder into ``eval_dir`` in the same interleaved rounds (see the module doc).
    Returns the number of runs evaluated."""
    from bench.rrf import default_camera
    from rrf.scene.path_tracing import high_spp_reference, path_tracer
    from rrf.realtime.renderer import STAGES as RSTAGES, render_frame
    from rrf.realtime.runs import load_run
    from rrf.scene.backend import init_mitsuba

    todo = [Path(d) for d in run_dirs if not (Path(d) / "eval_frame.json").is_file() and (Path(d) / "model.npz").is_file()]
    if not todo:
        return 0
    info = init_mitsuba(opts["eval.backend"], 0)
    W, H = int(opts["eval.width"]), int(opts["eval.height"])
    spp, reps, seed = int(opts["eval.spp"]), int(opts["eval.repeats"]), int(opts["eval.seed"])
    ladder = parse_int_list(opts["eval.ladder"])
    eval_dir.mkdir(parents=True, exist_ok=True)
    by_scene: dict = {}
    for d in todo:
        scene, model, _ = load_run(str(d))
        key = f"{scene.name}_{scene.fingerprint[:8]}_{W}x{H}"
        by_scene.setdefault(key, {"scene": scene, "runs": []})["runs"].append((d, model))
    for key, grp in by_scene.items():
        scene = grp["scene"]
        cam = default_camera(scene, W, H)
        light = np.asarray(scene.defaults.light, np.float64)
        scene.set_light(light)
        ref_path = eval_dir / f"reference_{key}_{spp}spp.npy"
        if ref_path.is_file():
            ref = np.load(ref_path)
        else:
            log(f"[gather] reference {scene.name} {W}x{H} at {spp} spp ...")
            ref, _ = high_spp_reference(scene, cam, spp, seed)
            write_atomic(ref_path, lambda tmp: np.save(tmp, ref), suffix=".npy")
        render_pt = path_tracer(scene, cam, seed + 2000)  # round r: seed + 1000 (r + 2) + spp
        tasks, last = {}, {}

        def rrf_task(name, model):
            def run(r):
                fr = render_frame(scene, model, cam, light[None])
                last[name] = fr.rgb
                return fr.times_ms
            return run

        def pt_task(name, s):
            def run(r):
                t0 = time.perf_counter()
                img = render_pt(int(s), r)
                ms = 1e3 * (time.perf_counter() - t0)
                last[name] = img.astype(np.float32)
                return ms
            return run

        for d, model in grp["runs"]:
            tasks[str(d)] = rrf_task(str(d), model)
        for s in ladder:
            tasks[f"pt{s}"] = pt_task(f"pt{s}", s)
        log(f"[gather] {scene.name}: {len(grp['runs'])} RRF runs and the path tracer at {ladder} spp, "
            f"{reps} interleaved rounds at {W}x{H} ...")
        res = interleaved(tasks, reps)
        rows = []
        for s in ladder:
            rows.append({"spp": int(s), "seconds": summarize([v / 1e3 for v in res[f"pt{s}"]]),
                         **image_metrics(last[f"pt{s}"], ref)})
        write_json_atomic(eval_dir / f"path_tracer_{key}.json", {
            "kind": "path_tracer_ladder", "scene": scene.name, "width": W, "height": H, "reference_spp": spp,
            "repeats": reps, "backend": info.variant, "rows": rows,
            "note": "timed in the same interleaved rounds as the RRF runs evaluated with it"})
        for d, _ in grp["runs"]:
            stages = {st: summarize([t[st] for t in res[str(d)]]) for st in RSTAGES}
            m = image_metrics(last[str(d)], ref)
            rec = {"scene": scene.name, "eval_width": W, "eval_height": H, "eval_repeats": reps, "reference_spp": spp,
                   "frame_ms": stages["total"]["median"], "frame_ms_min": stages["total"]["min"],
                   "frame_ms_max": stages["total"]["max"], **m, "stages_ms": stages, "backend": info.variant,
                   "interleaved_with": len(tasks)}
            write_json_atomic(d / "eval_frame.json", rec)
            log(f"[gather] {d}: {rec['frame_ms']:.1f} ms per frame, relMSE {m['relmse']:.4f}, FLIP {m['flip']:.4f}")
    return len(todo)
