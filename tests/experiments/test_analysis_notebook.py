"""The analysis notebook (experiments/analysis.ipynb, jupytext twin experiments/analysis.py) runs headless
on a tiny results table and draws its figures."""
import os


from experiments import gather as G

from .sweep_records import write_records
from tests.paths import REPO

ROOT = REPO
NB = ROOT / "experiments" / "analysis.ipynb"
PY = ROOT / "experiments" / "analysis.py"


def test_notebook_matches_its_jupytext_twin():
    import jupytext

    nb = jupytext.read(NB)
    twin = jupytext.read(PY)
    code = lambda n: [(c.cell_type, c.source.strip()) for c in n.cells]  # noqa: E731
    assert code(nb) == code(twin), "run: .venv/bin/jupytext --sync experiments/analysis.py"


def test_notebook_runs_headless_on_a_tiny_table(tmp_path):
    import nbformat
    from nbclient import NotebookClient

    write_records(tmp_path)
    table = G.run([str(tmp_path), f"out={tmp_path / 'results.csv'}", "figures=none"], log=lambda m: None)["table"]
    nb = nbformat.read(NB, as_version=4)
    figs = tmp_path / "nbfig"
    env = {"RRF_RESULTS": str(table), "RRF_FIGURES": str(figs), "MPLBACKEND": None}  # the kernel's inline backend
    old = {k: os.environ.get(k) for k in env}
    for k, v in env.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
    try:
        NotebookClient(nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(ROOT)}}).execute()
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    text = "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "rows from" in text and "settings on the front" in text
    assert "| cornell_glossy | 512x512 |" in text  # the bench_rrf stage table
    assert "exponent" in text and "bidirectional m=3" in text
    made = sorted(p.stem for p in figs.glob("*.png"))
    assert made == sorted(["trade_cornell_box", "trade_cornell_glossy", "size_time_cornell_box", "size_time_cornell_glossy",
                           "bframes_cornell_box", "scaling"])
    images = sum(1 for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
                 if "image/png" in o.get("data", {}))
    assert images == len(made)
