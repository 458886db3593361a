"""``python -m experiments.COMMAND --help``: what the command does, its required keys, its keys with
defaults and descriptions and the sections it reads, in under 60 lines, before Hydra (whose own help
lists every section as YAML); ``--help SECTION``; ``gather --help``; ``--no-png``."""
import dataclasses
import os
import subprocess
import sys
import typing

import pytest

from experiments.command_help import help_request
from experiments.common import compose_jobs, flags_as_overrides, help_page
from experiments.config import SCHEMAS
from tests.paths import REPO

REQUIRED = {"train_rrf": [], "render_rrf": ["run_dir", "out"], "reference": ["out"],
            "interpolate": ["prev", "next", "out_dir"], "animate": [], "bench_rrf": [], "bench_reproject": [],
            "bench_scaling": [], "bench_scene_load": [], "bench_stages": [], "compare": ["a", "ref"], "train_rrf_cluster": []}


def _run(*args, timeout=120):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", *args], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=timeout)


def _fields(cls):
    hints = typing.get_type_hints(cls)
    return [(f, hints[f.name]) for f in dataclasses.fields(cls)]


def _is_section(tp):
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


@pytest.mark.parametrize("command", sorted(SCHEMAS))
def test_help_explains_the_command_in_under_60_lines(command):
    proc = _run(f"experiments.{command}", "--help")
    assert proc.returncode == 0 and not proc.stderr.strip(), proc.stderr[-2000:]
    out = proc.stdout
    lines = out.splitlines()
    assert 10 <= len(lines) < 60, len(lines)
    assert "Powered by Hydra" not in out and "== Config ==" not in out  # Hydra's own help is not reached
    # what the command does: the opening of its module docstring
    first = __import__(f"experiments.{command}", fromlist=["_"]).__doc__.strip().splitlines()[0]
    assert first.replace("``", "")[:40] in out
    # its required keys, named on the required line and marked at their own line
    req_line = next(ln for ln in lines if ln.startswith("required: "))
    for k in REQUIRED[command]:
        assert f"{k}=" in req_line and any(ln.strip().startswith(f"{k} = (required)") for ln in lines), k
    if not REQUIRED[command]:
        assert "none" in req_line
    schema = SCHEMAS[command]
    for f, tp in _fields(schema):
        if _is_section(tp):  # one line per section, with its keys
            assert any(ln.startswith(f"  {f.name}: ") for ln in lines), f.name
            assert all(g.name in out for g, _ in _fields(tp)), f.name
        else:  # a job key: its default and its description
            assert any(ln.startswith(f"  {f.name} = ") for ln in lines), f.name
            assert f.metadata["help"][:30] in " ".join(out.split()), f.name


def test_help_shows_the_defaults_the_command_composes():
    text = help_page("animate")
    assert "camera: origin" in text
    page = help_page("animate", "camera")
    assert "width = 192" in page  # configs/animate.yaml's own frame size, not the schema's 256
    assert "spp = 32" in help_page("train_rrf", "data", ["preset=debug"])
    assert "spp = 512" in help_page("train_rrf", "data")


@pytest.mark.parametrize("command", sorted(SCHEMAS))
def test_help_of_every_section_lists_its_keys_with_descriptions(command):
    for f, tp in _fields(SCHEMAS[command]):
        if not _is_section(tp):
            continue
        page = help_page(command, f.name)
        lines = page.splitlines()
        assert lines[0].startswith(f"{f.name}: ") and len(lines[0]) > len(f.name) + 10
        for g, gt in _fields(tp):
            if _is_section(gt):
                assert f"  {g.name}." in page
            else:
                line = next(ln for ln in lines if ln.startswith(f"  {g.name} = "))
                assert len(line) > len(g.name) + 8 and g.metadata["help"][:20] in " ".join(page.split()), g.name


def test_help_section_forms_and_a_nested_section():
    a, b = _run("experiments.train_rrf", "--help", "data"), _run("experiments.train_rrf", "--help=data")
    c = _run("experiments.train_rrf", "-h", "data")
    assert a.returncode == b.returncode == c.returncode == 0 and a.stdout == b.stdout == c.stdout
    assert a.stdout.startswith("data: ") and "spp = 512" in a.stdout and "train_lights = 48" in a.stdout
    nested = help_page("bench_rrf", "bench.optim")
    assert nested.startswith("bench.optim: ") and "adam_steps = 1500" in nested
    assert help_page("reference", "spp").startswith("spp = 256  samples per pixel")


def test_help_of_a_section_the_command_does_not_read_is_one_error_line():
    proc = _run("experiments.train_rrf", "--help", "animate")
    assert proc.returncode == 2 and not proc.stdout
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("error: ")
    assert "'animate'" in proc.stderr and "data" in proc.stderr  # names the sections it has


def test_help_requests_are_recognised():
    assert help_request(["preset=debug"]) is None
    assert help_request(["--help"]) == (None, [])
    assert help_request(["-h"]) == (None, [])
    assert help_request(["--help", "data"]) == ("data", [])
    assert help_request(["--help=data", "preset=debug"]) == ("data", ["preset=debug"])
    assert help_request(["preset=debug", "--help", "scene=x"]) == (None, ["preset=debug", "scene=x"])


def test_gather_help_prints_its_usage():
    proc = _run("experiments.gather", "--help")
    assert proc.returncode == 0 and not proc.stderr, proc.stderr
    assert "usage" in proc.stdout.lower() or "options" in proc.stdout
    from experiments.gather import OPTION_HELP

    assert all(f"  {k} = " in proc.stdout for k in OPTION_HELP)
    assert _run("experiments.gather", "-h").stdout == proc.stdout


def test_no_png_is_the_override_png_false():
    assert flags_as_overrides(["--no-png", "out=a.exr"]) == ["png=false", "out=a.exr"]
    for command in ("reference", "render_rrf", "interpolate"):
        assert compose_jobs(command, flags_as_overrides(["--no-png"]))[0].png is False
        assert compose_jobs(command, [])[0].png is True
    # through the entry point: the flag becomes the override before the check (a command without PNGs refuses it)
    for command in ("train_rrf", "animate"):  # animate's frame PNGs make its video and contact sheet
        proc = _run(f"experiments.{command}", "--no-png")
        assert proc.returncode == 2 and "unknown config key 'png'" in proc.stderr and proc.stderr.count("\n") == 1
    proc = _run("experiments.reference", "--no-png", "out=ref.txt")
    assert proc.returncode == 2 and proc.stderr.strip() == "error: out must end in .exr, got ref.txt", proc.stderr


def test_help_into_a_pipe_closed_early_ends_quietly():
    """``--help | head -1``: the reader closes the pipe; the command exits 0 without a traceback."""
    proc = subprocess.Popen([sys.executable, "-m", "experiments.reference", "--help"], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=0)
    proc.stdout.close()  # before the page is written: its write meets a closed pipe
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 0 and "Traceback" not in err, err
