"""Every command line the README and the pages under ``docs/`` show composes as Hydra will run it
(``experiments.common.compose_jobs``): a documented override that the schema rejects fails here, not in a
user's shell. The movable-object example is also carried through to the scene layer's own parsing of it,
and every relative link of those pages points at a file of the repository."""
import os
import re
import shlex
from pathlib import Path

import pytest

from experiments.common import compose_jobs
from experiments.config import SCHEMAS
from tests.paths import REPO

README = REPO / "README.md"
DOCS = sorted((REPO / "docs").rglob("*.md"))
PAGES = [README, *DOCS]
FENCED = re.compile(r"```[a-z]*\n(.*?)```", re.S)
INLINE = re.compile(r"`([^`]*python -m experiments\.[^`]*)`")
LINK = re.compile(r"\]\(([^)\s]+)\)")


def documented_commands(text: str) -> list[tuple[str, list[str]]]:
    """(command, argv) of every ``python -m experiments.X ...`` line: in fenced blocks (with ``\\``
    continuations, ``#`` comments dropped) and in inline code spans (which may wrap over lines)."""
    lines = []
    for block in FENCED.findall(text):
        lines += [ln for ln in block.replace("\\\n", " ").splitlines() if "python -m experiments." in ln]
    lines += [" ".join(s.split()) for s in INLINE.findall(FENCED.sub("", text))]
    out = []
    for ln in lines:
        args = shlex.split(ln, comments=True)
        for i in [k for k, a in enumerate(args) if a == "-m" and k + 1 < len(args) and args[k + 1].startswith("experiments.")]:
            rest = args[i + 2:]
            stop = next((k for k, a in enumerate(rest) if a in ("&&", ";", "|")), len(rest))
            out.append((args[i + 1].split(".", 1)[1], rest[:stop]))
    return out


def page_commands(page) -> list[tuple[str, list[str]]]:
    return [c for c in documented_commands(page.read_text()) if c[0] in SCHEMAS]


def as_overrides(command: str, argv: list[str]) -> list[str]:
    """The overrides a command line stands for: compare's bare frame paths become ``a=``/``ref=``, as its
    entry point turns them."""
    if command == "compare":
        from experiments.compare import keys_from_positional

        return keys_from_positional(argv)
    return argv


README_COMMANDS = page_commands(README)
COMMANDS = [(page.relative_to(REPO).as_posix(), c, argv) for page in PAGES for c, argv in page_commands(page)]


def test_the_readme_shows_the_commands_a_user_starts_with():
    names = {c for c, _ in README_COMMANDS}
    assert {"animate", "reference", "train_rrf", "render_rrf", "interpolate", "bench_rrf", "bench_reproject",
            "bench_scaling"} <= names, names
    assert any("scene.movable=" in " ".join(argv) for c, argv in README_COMMANDS)


def test_the_docs_pages_exist_and_quote_commands():
    names = {p.relative_to(REPO).as_posix() for p in DOCS}
    assert {"docs/design.md", "docs/scenes.md"} <= names, names
    assert any(page != "README.md" for page, _, _ in COMMANDS)


@pytest.mark.parametrize("page, command, argv", COMMANDS,
                         ids=[f"{p}: {c} {' '.join(a)}"[:100] for p, c, a in COMMANDS])
def test_every_documented_command_line_composes(page, command, argv):
    jobs = compose_jobs(command, as_overrides(command, argv))
    assert jobs, f"{page}: {command} {argv}: no job composed"


def heading_anchors(text: str) -> set[str]:
    """GitHub's anchors of a page's headings: lower case, punctuation dropped, spaces as hyphens."""
    heads = re.findall(r"^#+ (.+)$", FENCED.sub("", text), re.M)
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in heads}


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(REPO).as_posix() for p in PAGES])
def test_relative_links_point_inside_the_repository(page):
    """A link that is not a URL names a file of the repository (no path outside it), and its
    ``#anchor``, if any, a heading of that file."""
    bad = []
    for target in LINK.findall(FENCED.sub("", page.read_text())):
        if re.match(r"[a-z]+://|mailto:", target):
            continue
        file, _, anchor = target.partition("#")
        path = (page.parent / file).resolve() if file else page.resolve()
        if not path.is_relative_to(REPO.resolve()) or not path.exists():
            bad.append(target)
        elif anchor and path.suffix == ".md" and anchor not in heading_anchors(path.read_text()):
            bad.append(target)
    assert not bad, f"{page.name}: links that leave the repository or name no file or heading: {bad}"


def test_integer_ranges_of_the_movable_example_reach_the_scene_as_floats():
    """OmegaConf rejects an integer inside a List[List[float]]: the README's own movable example
    (``translation:[[0,0,0],[0,0,0.32]],angle:[0,40]``) must compose and declare the range it says."""
    import numpy as np

    from rrf.scene.load import load_scene
    from rrf.scene.poses import declare_from_config

    (cfg,) = compose_jobs("train_rrf", ["scene=cornell_box",
                                        "scene.movable=[{object:small-box,translation:[[0,0,0],[0,0,0.32]],angle:[0,40]}]"])
    scene = declare_from_config(load_scene("cornell_box"), cfg.scene)
    rng = scene.movable["small-box"]
    np.testing.assert_array_equal(rng.translation, [[0.0, 0.0, 0.0], [0.0, 0.0, 0.32]])
    np.testing.assert_array_equal(rng.angle, [0.0, 40.0])


# --- The README's Commands block, top to bottom -----------------------------------------------------

DEBUG = "preset=debug"
NO_PRESET = {"compare"}  # two frame files in, numbers and a picture out: nothing to shrink
COPIED = ("bench", "configs", "docs", "experiments", "frames", "report", "reproject", "rrf", "scripts", "sequence",
          "README.md", "pyproject.toml")


def commands_block(text: str) -> list[str]:
    """The shell lines of the first fenced block under the README's "## Commands" heading
    (``\\`` continuations joined)."""
    section = text.split("\n## Commands\n", 1)[1].split("\n## ", 1)[0]
    block = FENCED.search(section).group(1)
    return [ln for ln in block.replace("\\\n", " ").splitlines() if ln.strip()]


def with_debug(line: str) -> str:
    """The line as written, with ``preset=debug`` appended to a ``python -m experiments.X`` command
    (before its ``#`` comment) unless it has it already or has no preset (``NO_PRESET``)."""
    if "python -m experiments." not in line or any(f"python -m experiments.{c} " in line for c in NO_PRESET):
        return line
    code = line.split(" #", 1)[0].rstrip()
    return code if DEBUG in code.split() else f"{code} {DEBUG}"


def parsed(line: str) -> tuple[str, list[str], dict]:
    """(command, argv, key=value overrides) of a block line; the command of a non-experiments line is
    its program's name (``jupyter``)."""
    cmds = documented_commands("```\n" + line + "\n```")
    if cmds:
        command, argv = cmds[0]
    else:
        args = shlex.split(line, comments=True)
        words = [a for a in args if "=" not in a or a.startswith("-")]
        command, argv = words[0].rsplit("/", 1)[-1], args
    return command, argv, dict(a.split("=", 1) for a in argv if "=" in a and not a.startswith("-"))


def promised_outputs(line: str) -> list[tuple[str, str | None]]:
    """(glob pattern relative to the working folder, the name the README's table gives it or None when
    the command line names it) of what a block line writes."""
    command, argv, kv = parsed(line)
    if command in ("reference", "render_rrf"):
        return [(kv["out"], None), (kv["out"] + ".json", "FILE.exr.json")]
    if command == "compare":
        return [(kv["out"], None), (kv["out"] + ".json", "FILE.png.json")]
    if command == "train_rrf":
        return [(f"runs/train_rrf/{kv.get('scene', 'cornell_box')}/{f}", f) for f in ("model.npz", "metrics.json", "config.yaml")]
    if command == "interpolate":
        d, n = kv["out_dir"], int(kv["n"])
        return [(f"{d}/b_{k}.exr", "b_K.exr") for k in range(1, n)] + [(f"{d}/interpolate.json", "interpolate.json")]
    if command == "animate":
        d = kv.get("animate.out_dir", "runs/animate")
        return [(f"{d}/{f}", f) for f in ("report.md", "metrics.json", "contact_sheet.png")] + [(f"{d}/frames/*.exr", "frames/")]
    if command in ("bench_rrf", "bench_reproject", "bench_scaling"):
        files = {"bench_rrf": ("report.md", "results.json"), "bench_reproject": ("summary.md", "results.json", "results.csv"),
                 "bench_scaling": ("scaling.png",)}[command]
        return [(f"runs/{command}/*/{f}", f) for f in files]
    if command == "gather":
        return [(f"runs/sweeps/{kv['sweep']}/results.csv", "results table")]
    if command == "jupyter":
        nb = next(a for a in argv if a.endswith(".ipynb"))
        out = next(a.split("=", 1)[1] for a in argv if a.startswith("--output="))
        return [(os.path.normpath(Path(nb).parent / f"{out}.ipynb"), None)]
    raise AssertionError(f"no promised outputs known for {line!r}")


BLOCK = commands_block(README.read_text())


def _view(section, base: tuple) -> tuple:
    """(origin, target, up, fov) of a composed camera section, ``base``'s parts where it leaves them unset."""
    keys = ("origin", "target", "up", "fov")
    return tuple(base[i] if section[k] is None else float(section[k]) if k == "fov" else tuple(section[k])
                 for i, k in enumerate(keys))


def test_the_commands_block_chains_render_rrf_into_interpolate():
    """Every file a block line reads is written by a line above it: the trained run, the two I-frames
    (the earlier with fwd.* to the later's view, the later with bwd.* to the earlier's), the results table."""
    from rrf.scene.library import CORNELL_DEFAULTS

    written, renders = [], {}
    for line in BLOCK:
        command, argv, kv = parsed(with_debug(line))
        jobs = compose_jobs(command, as_overrides(command, argv)) if command in SCHEMAS else None
        assert jobs is None or jobs, f"{line}: no job composed with {DEBUG}"
        if command == "render_rrf":
            assert kv["run_dir"] in [str(Path(p).parent) for p, _ in written], f"{line}: run_dir not trained above"
            renders[kv["out"]] = jobs[0]
        if command == "interpolate":
            a, b = renders[kv["prev"]], renders[kv["next"]]
            d = CORNELL_DEFAULTS
            base = (tuple(d.camera_origin), tuple(d.camera_target), tuple(d.camera_up), float(d.camera_fov))
            va, vb = _view(a.camera, base), _view(b.camera, base)
            assert _view(a.next_camera, va) == vb and _view(b.prev_camera, vb) == va, (va, vb)
        if command == "jupyter":
            results = line.split("RRF_RESULTS=", 1)[1].split()[0]
            assert results in [p for p, _ in written], "the notebook's table is not written above"
            assert promised_outputs(line)[0][0].startswith("runs/"), "the notebook writes into the source tree"
        written += promised_outputs(line)


def test_the_commands_table_names_what_the_block_checks():
    table = README.read_text().split("\n## Commands\n", 1)[1].split("```", 1)[0]
    rows = {m.group(1): m.group(0) for m in re.finditer(r"^\| `([a-z_]+)` \|.*$", table, re.M)}
    for line in BLOCK:
        command = parsed(line)[0]
        for _, name in promised_outputs(line):
            if name is not None and command in rows:
                assert name in rows[command], f"the table's row of {command} does not name {name}"


@pytest.mark.slow
def test_the_commands_block_runs_top_to_bottom(tmp_path):
    """Each line of the block as written, with preset=debug appended, in a fresh copy of the repository
    (its .venv linked): exit status 0 and the files the README promises (flows where render_rrf was given
    a neighbour)."""
    import shutil
    import subprocess

    from frames.exr import read_frame

    work = tmp_path / "repo"
    for name in COPIED:
        src = REPO / name
        (shutil.copytree(src, work / name, ignore=shutil.ignore_patterns("__pycache__")) if src.is_dir()
         else shutil.copy(src, work / name))
    (work / ".venv").symlink_to((REPO / ".venv").resolve())
    env = {**os.environ, "PYTHONPATH": str(work), "MPLBACKEND": "Agg"}
    for line in BLOCK:
        run = with_debug(line)
        proc = subprocess.run(["bash", "-c", run], cwd=work, env=env, capture_output=True, text=True, timeout=1500)
        assert proc.returncode == 0, f"{run}\n{proc.stderr[-3000:]}"
        for pattern, _ in promised_outputs(line):
            assert list(work.glob(pattern)), f"{run}: wrote no {pattern}"
        command, _, kv = parsed(run)
        if command == "render_rrf":
            ch = read_frame(work / kv["out"])
            assert ("fwd.X" in ch) == any(k.startswith("next_") for k in kv), kv
            assert ("bwd.X" in ch) == any(k.startswith("prev_") for k in kv), kv
    assert not list((work / "experiments").glob("*_run*.ipynb")), "the notebook wrote into the source tree"
