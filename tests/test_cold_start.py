"""The cold start: numba's cache location on a read-only install, the compile notice, warm-up."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from numba import njit

from ikgym.benchmarks.cli import main
from ikgym.envs import jit

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("robots", "inverses", "fitting", "envs", "benchmarks")
IMPORT = "import ikgym.envs.compiled, ikgym.fitting.compiled; print('imported')"  # the kernels


def _read_only_run(tmp_path: Path, temp_writable: bool) -> subprocess.CompletedProcess:
    """``IMPORT`` from a read-only copy of the package with a read-only HOME (a read-only bind
    mount in a private mount namespace, since root ignores file modes)."""
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        pytest.skip("needs root and unshare for a read-only bind mount")
    box = tmp_path / "box"
    for name in PACKAGES:
        shutil.copytree(ROOT / name, box / "pkg" / "ikgym" / name,
                        ignore=shutil.ignore_patterns("__pycache__"))
    (box / "home").mkdir()
    temp = tmp_path / "temp"
    temp.mkdir()
    # tempfile tries TMPDIR, /tmp, /var/tmp, /usr/tmp and the working folder: all read-only
    read_only = "".join(f"mount --bind {d} {d} && mount -o remount,ro,bind {d} && "
                        for d in ("/tmp", "/var/tmp") if os.path.isdir(d))
    read_only = "" if temp_writable else read_only  # /tmp holds TMPDIR
    script = (f"mount --bind {box} {box} && mount -o remount,ro,bind {box} && "
              f"mount --bind {temp} {temp} && {read_only}exec \"$0\" -c \"$1\"")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(HOME=str(box / "home"), PYTHONPATH=str(box / "pkg"), TMPDIR=str(temp))
    run = subprocess.run(["unshare", "-m", "sh", "-c", script, sys.executable, IMPORT],
                         env=env, capture_output=True, text=True, cwd=tmp_path, timeout=300)
    if "mount" in run.stderr and "permission denied" in run.stderr.lower():
        pytest.skip("mount namespaces are not permitted here")
    return run


def test_read_only_install_caches_in_a_private_temporary_folder(tmp_path):
    run = _read_only_run(tmp_path, temp_writable=True)
    assert run.returncode == 0, run.stderr
    assert "imported" in run.stdout
    assert run.stderr.count("numba caches the env kernels in") == 1, run.stderr
    folder = tmp_path / "temp" / f"ikgym-numba-{os.getuid()}"
    assert folder.is_dir() and folder.stat().st_mode & 0o077 == 0


def test_read_only_install_and_temp_compiles_uncached(tmp_path):
    run = _read_only_run(tmp_path, temp_writable=False)
    assert run.returncode == 0, run.stderr
    assert "imported" in run.stdout
    assert run.stderr.count("compile in every process") == 1, run.stderr
    assert "Traceback" not in run.stderr


def test_notice_once_when_a_kernel_compiles(capsys):
    @njit
    def kernel(x):
        return x + 1

    for _ in range(2):
        with jit.first_call(kernel):
            kernel(1)
    err = capsys.readouterr().err
    assert err.count("compiling the numba kernel kernel once") == 1
    assert "not cached" in err  # a kernel without a cache says so

    @njit
    def other(x):
        return x

    other(1)  # compiled already in this process: no notice
    with jit.first_call(other):
        other(1)
    assert capsys.readouterr().err == ""


def test_compile_command_reports_every_entry_kernel(capsys):
    from ikgym.benchmarks.paths import continuation

    assert main(["compile"]) == 0
    out = capsys.readouterr().out.splitlines()
    planner = [continuation.quasi_static_kernel, continuation.follow_kernel]
    assert [line.split(":")[0] for line in out] == [k.py_func.__name__
                                                    for k in jit.ENTRIES + planner]
    assert all(" in " in line and "specialisation" in line for line in out)
    assert all(k.signatures for k in planner)  # compiled: a later first call needs no notice
