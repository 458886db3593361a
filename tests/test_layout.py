"""The house rules of the layout: the import direction (pyproject.toml [tool.importlinter]) holds, no
modules import each other in a circle (deferred imports included), modules and functions stay small, the
README stays short, and no tracked file cites a path outside the repository."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from tests.paths import REPO

PACKAGES = ("frames", "report", "rrf", "reproject", "sequence", "bench", "experiments")
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80
MAX_PARAMETERS = 12
MAX_README_LINES = 300


def test_import_contracts_hold():
    exe = Path(sys.executable).parent / "lint-imports"
    r = subprocess.run([str(exe)], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "0 broken" in r.stdout


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]
    for root in edges:
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(edges.get(w, ())))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def test_cycle_finder_finds_a_planted_circle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle():
    import grimp

    graph = grimp.build_graph(*PACKAGES)
    # A package's __init__ that only hands names on is its face, not a room of its own: a submodule that
    # imports its parent package reaches the sibling the name comes from, which grimp records as an edge
    # to the package; dropping the edges into packages from their own submodules keeps real circles only.
    edges = {m: {t for t in graph.find_modules_directly_imported_by(m) if not m.startswith(t + ".")}
             for m in graph.modules}
    assert _cycles(edges) == []


def _python_files():
    for p in PACKAGES:
        yield from sorted((REPO / p).rglob("*.py"))


def test_modules_and_functions_stay_small():
    too_long, long_functions, many_parameters = [], [], []
    for f in _python_files():
        src = f.read_text()
        name = f.relative_to(REPO)
        if len(src.splitlines()) > MAX_MODULE_LINES:
            too_long.append(f"{name}: {len(src.splitlines())} lines")
        for node in ast.walk(ast.parse(src)):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            lines = node.end_lineno - node.lineno + 1
            a = node.args
            params = [*a.posonlyargs, *a.args, *a.kwonlyargs] + [x for x in (a.vararg, a.kwarg) if x]
            if a.args and a.args[0].arg in ("self", "cls"):
                params = params[1:]
            if lines > MAX_FUNCTION_LINES:
                long_functions.append(f"{name}:{node.name}: {lines} lines")
            if len(params) > MAX_PARAMETERS:
                many_parameters.append(f"{name}:{node.name}: {len(params)} parameters")
    assert not too_long, f"modules over {MAX_MODULE_LINES} lines: {too_long}"
    assert not long_functions, f"functions over {MAX_FUNCTION_LINES} lines: {long_functions}"
    assert not many_parameters, f"functions over {MAX_PARAMETERS} parameters: {many_parameters}"


def test_readme_is_short():
    n = len((REPO / "README.md").read_text().splitlines())
    assert n <= MAX_README_LINES, f"README.md has {n} lines (at most {MAX_README_LINES}: the rest belongs in docs/)"


def _tracked_text_files():
    r = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip("not a git checkout")
    for rel in r.stdout.splitlines():
        p = REPO / rel
        if p.suffix in {".py", ".md", ".yaml", ".toml", ".sh", ".ipynb", ".txt", ".xml", ".json", ".cfg"} and p.is_file():
            yield rel, p


def test_no_file_cites_a_path_outside_the_repository():
    bad = []
    for rel, p in _tracked_text_files():
        if rel == "tests/test_layout.py":
            continue
        text = p.read_text(errors="replace")
        for needle in ("../shared", "shared/DESIGN.md", "/work/"):
            if needle in text:
                bad.append(f"{rel}: {needle}")
    assert not bad, f"paths outside the repository: {bad}"
