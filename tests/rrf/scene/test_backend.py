"""Mitsuba variant choice (rrf.scene.backend), including the scalar fallback without libLLVM."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from rrf.scene import backend
from rrf.scene.backend import choose_variant, find_libllvm
from tests.paths import REPO



def test_auto_without_libllvm_falls_back_to_scalar_with_one_warning(monkeypatch):
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert choose_variant("auto", search_globs=()) == ("scalar_rgb", None)
    assert len(caught) == 1
    assert issubclass(caught[0].category, RuntimeWarning)
    msg = str(caught[0].message)
    assert "libLLVM" in msg and "scalar_rgb" in msg and "\n" not in msg


def test_forced_llvm_without_libllvm_is_an_error(monkeypatch):
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    with pytest.raises(RuntimeError, match="libLLVM"):
        choose_variant("llvm_ad_rgb", search_globs=())


def test_scalar_request_and_bad_names(monkeypatch):
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning for an explicit scalar request
        assert choose_variant("scalar_rgb", search_globs=()) == ("scalar_rgb", None)
    with pytest.raises(ValueError, match="backend.variant"):
        choose_variant("cuda_ad_rgb")


def _fake(tmp_path, *names):
    for n in names:
        (tmp_path / n).write_bytes(b"\x7fELF fake")
    return (str(tmp_path / "libLLVM*"),)


def test_find_libllvm_ignores_llvm_14_and_15(tmp_path, monkeypatch):
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    globs = _fake(tmp_path, "libLLVM-14.so.1", "libLLVM-15.so", "libLLVM-19.so")
    assert find_libllvm(globs) == str(tmp_path / "libLLVM-19.so")
    assert choose_variant("auto", search_globs=globs) == ("llvm_ad_rgb", str(tmp_path / "libLLVM-19.so"))
    (tmp_path / "libLLVM-19.so").unlink()
    assert find_libllvm(globs) is None  # only 14 and 15 left
    with pytest.raises(RuntimeError, match="libLLVM"):
        choose_variant("llvm_ad_rgb", search_globs=globs)


def test_find_libllvm_prefers_newest_and_reads_both_name_styles(tmp_path, monkeypatch):
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    globs = _fake(tmp_path, "libLLVM-16.so", "libLLVM.so.18.1", "libLLVM-17.so.1", "libLLVM-14.0.6.so.1")
    assert find_libllvm(globs) == str(tmp_path / "libLLVM.so.18.1")
    assert find_libllvm(globs, min_major=19) is None


def test_find_libllvm_environment_variable(tmp_path, monkeypatch):
    globs = _fake(tmp_path, "libLLVM-17.so")
    old = tmp_path / "old" / "libLLVM-15.so"
    old.parent.mkdir()
    old.write_bytes(b"")
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(old))  # too old: ignored, the search decides
    assert find_libllvm(globs) == str(tmp_path / "libLLVM-17.so")
    custom = tmp_path / "old" / "my-llvm.so"
    custom.write_bytes(b"")
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(custom))  # version unknown: trusted
    assert find_libllvm(globs) == str(custom)
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(tmp_path / "missing.so"))  # absent: ignored
    assert find_libllvm(()) is None


def test_init_mitsuba_is_once_per_process(mi):
    info = backend.init_mitsuba()
    assert info.variant == mi.variant()
    assert backend.init_mitsuba(info.variant) is info
    other = "scalar_rgb" if info.variant != "scalar_rgb" else "llvm_ad_rgb"
    with pytest.raises(RuntimeError, match="already initialised"):
        backend.init_mitsuba(other)
    assert backend.is_vectorized() == info.variant.startswith("llvm")


def test_scalar_variant_reference_end_to_end(tmp_path, scenes, tiny_camera):
    """The scalar fallback renders a whole reference frame; it agrees with the LLVM variant here."""
    from frames.exr import read_frame
    from rrf.scene.camera import primary_rays
    from rrf.scene.gbuffer import render_gbuffer
    from rrf.scene.reference import trace_paths

    out = tmp_path / "s.exr"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run(
        [sys.executable, "-m", "experiments.reference", "backend.variant=scalar_rgb", "camera.width=4",
         "camera.height=3", "spp=2", f"out={out}"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    ch = read_frame(out, required=["R", "G", "B", "direct.R", "direct.G", "direct.B", "indirect.R", "Z"])
    rec = json.loads(Path(str(out) + ".json").read_text())
    assert rec["backend"] == "scalar_rgb" and rec["spp"] == 2
    # progress counts spp, not spp x pixels (plain lines: stderr is a pipe, report.progress)
    assert re.search(r"done, 2(\.0)?/2 spp", proc.stderr), proc.stderr
    # Same default camera and light in this (LLVM or scalar) process: depth and the noise-free direct part.
    sc = scenes("cornell_box")
    cam = tiny_camera(width=4, height=3)
    g, _ = render_gbuffer(sc, cam, with_direct=False)
    np.testing.assert_allclose(ch["Z"], g.depth, rtol=1e-5)
    o, d = primary_rays(cam)
    direct = trace_paths(sc, o, d, spp=1, seed=0, max_depth=2).reshape(3, 4, 3)
    np.testing.assert_allclose(np.stack([ch["direct.R"], ch["direct.G"], ch["direct.B"]], -1), direct, rtol=1e-4, atol=1e-6)
