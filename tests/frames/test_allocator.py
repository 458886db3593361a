"""frames.allocator: the glibc malloc tunables a command restarts itself with."""
import os
import subprocess
import sys

from frames import allocator

_PRINT = ("import os, sys; from frames.allocator import restart_with_tunables; restart_with_tunables(); "
          "print(os.environ.get('GLIBC_TUNABLES', '-'), os.environ.get('RRF_MALLOC_TUNED', '-'), sys.argv[1:])")


def _run(env_extra: dict, *args) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("GLIBC_TUNABLES", allocator.MARK, allocator.OPT_OUT)}
    env.update(env_extra)
    return subprocess.run([sys.executable, "-c", _PRINT, *args], env=env, capture_output=True, text=True,
                          check=True).stdout.strip()


def test_merged_tunables_keep_the_users_own_values():
    assert allocator.merged_tunables(None) == "glibc.malloc.mmap_threshold=1073741824:glibc.malloc.top_pad=268435456"
    got = allocator.merged_tunables("glibc.malloc.top_pad=4096:glibc.malloc.hugetlb=1")
    assert got == "glibc.malloc.top_pad=4096:glibc.malloc.hugetlb=1:glibc.malloc.mmap_threshold=1073741824"
    assert allocator.active({"GLIBC_TUNABLES": got}) and not allocator.active({"GLIBC_TUNABLES": "glibc.malloc.top_pad=1"})


def test_a_process_restarts_once_with_the_tunables_and_its_arguments():
    out = _run({}, "a=1", "b c")
    assert out == "glibc.malloc.mmap_threshold=1073741824:glibc.malloc.top_pad=268435456 1 ['a=1', 'b c']"


def test_no_restart_where_set_already_or_switched_off():
    assert _run({"GLIBC_TUNABLES": "glibc.malloc.mmap_threshold=1:glibc.malloc.top_pad=2"}).startswith(
        "glibc.malloc.mmap_threshold=1:glibc.malloc.top_pad=2 -")
    assert _run({allocator.OPT_OUT: "0"}).startswith("- -")


def test_only_a_command_of_the_experiments_package_restarts_on_import():
    assert allocator.started_as_command(["python", "-m", "experiments.animate", "camera.width=64"])
    assert not allocator.started_as_command(["python", "-m", "pytest", "-q"])
    assert not allocator.started_as_command(["python", "-m", "experimentsfoo.x"])
    assert not allocator.started_as_command(["python", "script.py"]) and not allocator.started_as_command(["python"])
