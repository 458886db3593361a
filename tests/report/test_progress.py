"""report.progress: a tqdm bar on a terminal, whole lines without carriage returns elsewhere (a bounded
number per stage), nothing when disabled; and a command run with stderr to a pipe writes plain lines."""
import io
import os
import subprocess
import sys

import pytest

from report import progress as P
from tests.paths import REPO


class Tty(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture(autouse=True)
def _default_on():
    P.set_enabled(True)
    yield
    P.set_enabled(True)


def test_plain_lines_have_no_carriage_return_and_a_bounded_count():
    s = io.StringIO()
    with P.progress(1000, "data train", "view", stream=s) as bar:
        for _ in range(1000):
            bar.update(1)
    out = s.getvalue()
    lines = out.splitlines()
    assert "\r" not in out and out.endswith("\n")
    assert lines[0] == "data train: started, 1000 view"
    assert lines[-1].startswith("data train: done, 1000/1000 view in ")
    # one line per tenth passed (10 % .. 90 %) between the start and the end
    assert [ln.split(": ")[1].split(" %")[0] for ln in lines[1:-1]] == [str(10 * k) for k in range(1, 10)]


def test_plain_lines_with_jumps_fractions_and_postfix():
    s = io.StringIO()
    bar = P.progress(4, "rrf (8, 4)", "leaf", stream=s)
    bar.update_to(1, round=0, val="0.5")
    bar.update_to(4, round=2, val="0.1")  # reaching the total: the end line says it
    bar.close()
    bar.close()  # closing twice writes one end line
    lines = s.getvalue().splitlines()
    assert len(lines) == 3 and lines[1] == "rrf (8, 4): 25 % (1/4 leaf) (round 0, val 0.5)"
    assert lines[2].startswith("rrf (8, 4): done, 4/4 leaf in ") and lines[2].endswith("(round 2, val 0.1)")
    s = io.StringIO()
    with P.progress(16, "reference", "spp", stream=s) as bar:
        for _ in range(64):
            bar.update(0.25)  # the path tracer reports fractions of its samples per pixel
    lines = s.getvalue().splitlines()
    assert 3 <= len(lines) <= 12 and lines[-1].startswith("reference: done, 16/16 spp")


def test_disabled_prints_nothing():
    s = io.StringIO()
    with P.progress(10, "x", enabled=False, stream=s) as bar:
        bar.update(5)
        bar.update_to(10, a=1)
    assert s.getvalue() == ""
    P.set_enabled(False)  # the process default a command's progress=false sets
    with P.progress(10, "x", stream=s) as bar:
        bar.update(10)
    assert list(P.track([1, 2, 3], "y")) == [1, 2, 3] and s.getvalue() == ""


def test_a_terminal_gets_a_tqdm_bar():
    s = Tty()
    with P.progress(3, "frames", "frame", stream=s) as bar:
        assert isinstance(bar, P.TqdmBar)
        bar.update(3)
    assert "frames" in s.getvalue() and "\r" in s.getvalue()


def test_track_counts_the_items():
    seen = []
    for item in P.track(list(range(20)), "references", "frame"):
        seen.append(item)
    assert seen == list(range(20))


def _reference(tmp_path, *extra):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "experiments.reference", "preset=debug", "camera.width=16",
                           "camera.height=16", f"out={tmp_path / 'ref.exr'}", *extra],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)


def test_a_command_with_stderr_to_a_pipe_writes_plain_lines(tmp_path):
    proc = _reference(tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "\r" not in proc.stderr and "\r" not in proc.stdout
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("reference: ")]
    assert lines[0] == "reference: started, 16 spp" and lines[-1].startswith("reference: done, 16/16 spp")
    assert len(lines) <= 12
    quiet = _reference(tmp_path, "progress=false")
    assert quiet.returncode == 0 and "reference: " not in quiet.stderr, quiet.stderr[-2000:]


def test_a_commands_progress_key_sets_the_process_default():
    """experiments.common.one_line_errors hands the composed config's ``progress`` to every bar, so library
    calls that do not take ``progress=`` (training data, the fit, the sequence) are silenced too."""
    from omegaconf import OmegaConf

    from experiments.common import one_line_errors

    seen = []

    @one_line_errors
    def main(cfg):
        seen.append(type(P.progress(5, "x", stream=io.StringIO())))

    main(OmegaConf.create({"progress": False}))
    main(OmegaConf.create({"progress": True}))
    assert seen == [P.Silent, P.PlainLines]
