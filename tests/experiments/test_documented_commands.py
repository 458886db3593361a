"""Every command line the README and the pages under ``docs/`` show composes as Hydra will run it
(``experiments.common.compose_jobs``): a documented override that the schema rejects fails here, not in a
user's shell. The movable-object example is also carried through to the scene layer's own parsing of it,
and every relative link of those pages points at a file of the repository."""
import re
import shlex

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
    jobs = compose_jobs(command, argv)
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
