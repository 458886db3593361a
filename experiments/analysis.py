# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # The speed-accuracy trade
#
# Reads one results table written by `python -m experiments.gather` (CSV or JSON: one row per run
# record, config keys as dotted columns) and draws the figures of the issue:
#
# 1. per scene, error (relMSE, FLIP) against time per frame for the RRF settings, with their Pareto
#    front and Mitsuba's path tracer at a range of spp on the same frame;
# 2. model size and training time against error;
# 3. B-frames: PSNR against ms per B-frame, the bidirectional settings against the baselines;
# 4. the per-stage timing table and the cost scaling curves with their fitted exponents.
#
# This file is the jupytext twin of `analysis.ipynb` (`jupytext --sync experiments/analysis.py`).
# Set `RESULTS` (or the environment variable `RRF_RESULTS`) to the table; `FIGURES` (or
# `RRF_FIGURES`) to a directory to also save the figures as PNG. The table and plotting functions live
# in the benchmark library (`bench.results`, `bench.results_plots`), so the command and the notebook
# draw the same figures.

# %% tags=["parameters"]
RESULTS = "runs/sweeps/rrf_small/results.csv"
FIGURES = None

# %%
import math
import os
import sys
from pathlib import Path

ROOT = Path.cwd()
while not (ROOT / "experiments").is_dir() and ROOT != ROOT.parent:  # run from the repo or experiments/
    ROOT = ROOT.parent
sys.path.insert(0, str(ROOT))

import matplotlib

if "ipykernel" not in sys.modules:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

from bench import results as R
from bench import results_plots as P
from report.summary import num, pareto_front

RESULTS = os.environ.get("RRF_RESULTS", RESULTS)
FIGURES = os.environ.get("RRF_FIGURES", FIGURES)
path = Path(RESULTS) if Path(RESULTS).is_absolute() else ROOT / RESULTS
if not path.is_file():
    raise SystemExit(f"no results table at {path}: write one with python -m experiments.gather, or set RRF_RESULTS")
rows = R.read_table(path)
kinds = {k: sum(r.get("kind") == k for r in rows) for k in dict.fromkeys(r.get("kind") for r in rows)}
print(f"{len(rows)} rows from {path}: {kinds}")


def save(fig, name):
    if FIGURES:
        out = Path(FIGURES)
        out.mkdir(parents=True, exist_ok=True)
        fig.savefig(out / f"{name}.png", dpi=90, bbox_inches="tight")


# %% [markdown]
# ## Error against time per frame
#
# Each point is one RRF setting (network size: colour; optimiser: marker), evaluated on the scene's
# default view; the red step line is the Pareto front (no other setting is both faster and more
# accurate); the dashed curve is the path tracer at the spp written beside each point, timed on the
# same frame in the same run.

# %%
scenes = list(dict.fromkeys(r.get("scene") for r in rows if r.get("kind") in ("train", "rrf_frame", "path_tracer")
                            and r.get("scene") and math.isfinite(num(r.get("frame_ms")))))
for scene in scenes:
    fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
    P.plot_trade(rows, "relmse", axs[0], scene)
    P.plot_trade(rows, "flip", axs[1], scene)
    save(fig, f"trade_{scene}")
    plt.show()

# %% [markdown]
# The Pareto-optimal RRF settings per scene:

# %%
for scene in scenes:
    rrf = [r for r in rows if r.get("kind") in ("train", "rrf_frame") and r.get("scene") == scene
           and math.isfinite(num(r.get("frame_ms"))) and math.isfinite(num(r.get("relmse")))]
    front = pareto_front([r["frame_ms"] for r in rrf], [r["relmse"] for r in rrf])
    print(f"{scene}: {len(front)} of {len(rrf)} settings on the front")
    for i in front:
        r = rrf[i]
        print(f"  {str(r.get('label')):28s} {num(r['frame_ms']):8.2f} ms  relMSE {num(r['relmse']):.4f}  "
              f"FLIP {num(r.get('flip')):.4f}  {num(r.get('model_bytes')) / 1e3:8.1f} KB")

# %% [markdown]
# ## Model size and training time against error

# %%
for scene in list(dict.fromkeys(r.get("scene") for r in rows if r.get("kind") == "train" and r.get("scene"))):
    fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
    P.plot_vs(rows, "model_bytes", ax=axs[0], scene=scene, xlabel="model size (bytes)")
    P.plot_vs(rows, "train_s", ax=axs[1], scene=scene, xlabel="training time (s)")
    save(fig, f"size_time_{scene}")
    plt.show()

# %% [markdown]
# ## B-frames: PSNR against time, with the baselines
#
# Mean PSNR over the B-frames k = 1..n-1 of a case and the median ms per B-frame; colour is n.

# %%
for scene in list(dict.fromkeys(r.get("scene") for r in rows if r.get("kind") == "bframe" and r.get("scene"))):
    fig, ax = plt.subplots(figsize=(5.6, 4))
    P.plot_bframes(rows, ax, scene)
    save(fig, f"bframes_{scene}")
    plt.show()
    pts = [p for p in R.bframe_points(rows) if p["scene"] == scene]
    for p in sorted(pts, key=lambda p: (str(p["method"]), num(p["n"]), num(p["iterations"], 0))):
        print(f"  {p['label']:32s} n={p['n']}  {p['psnr']:6.2f} dB  {p['ms']:8.3f} ms  fail {p['fail_fraction']:.4f}")

# %% [markdown]
# ## Per-stage frame timings
#
# From `experiments.bench_rrf` (the `stage` rows) when the table has them, else from the evaluated
# sweep runs; ms, median [min-max] over the timed renders after a warm-up.

# %%
print(R.timing_table(rows))

# %% [markdown]
# ## Scaling of each cost
#
# `experiments.bench_scaling`: log-log fits `ms ~ x^p` per series (p in the legend).

# %%
costs = list(dict.fromkeys(r.get("cost") for r in rows if r.get("kind") == "scaling"))
if costs:
    fig, axs = plt.subplots(1, len(costs), figsize=(4.2 * len(costs), 3.4), squeeze=False)
    for ax, c in zip(axs[0], costs):
        P.plot_scaling(rows, c, ax)
    save(fig, "scaling")
    plt.show()
    for c in costs:
        for s in dict.fromkeys(r.get("series") for r in rows if r.get("kind") == "scaling" and r.get("cost") == c):
            r = next(r for r in rows if r.get("kind") == "scaling" and r.get("cost") == c and r.get("series") == s)
            print(f"  {c:12s} {s:16s} exponent {num(r.get('exponent')):6.2f}")
else:
    print("no scaling rows (python -m experiments.bench_scaling, then gather its run directory)")
