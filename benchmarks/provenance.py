"""What a published result file records beside its figures: the command that made it, the
commit, the package versions, the machine and the wall time (one source for every result file
under docs/results/)."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from ..fitting.files import write_atomic

#: the distributions whose versions a result file records (absent ones are recorded as None)
PACKAGES = ("ikgym", "numpy", "scipy", "gymnasium", "numba", "stable-baselines3", "torch",
            "scikit-learn", "pin", "mujoco", "mink", "pin-pink", "qpsolvers", "daqp")


def versions(packages=PACKAGES) -> dict[str, str | None]:
    """Python's version and each installed distribution's (None when it is not installed)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in packages:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def commit() -> str | None:
    """The checkout's HEAD (with ``+dirty`` when tracked files differ from it), or None outside
    a git checkout."""
    here = Path(__file__).resolve().parent
    try:
        def git(*args):
            return subprocess.run(["git", *args], cwd=here, capture_output=True, text=True,
                                  timeout=10, check=True).stdout.strip()

        sha = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return None
    return sha + ("+dirty" if dirty else "") if sha else None


def machine() -> dict:
    """Platform, processor, core count and the 1/5/15-minute load averages at the time."""
    return {"platform": platform.platform(), "processor": platform.machine(),
            "cpus": os.cpu_count(), "load_average": [round(x, 2) for x in os.getloadavg()]}


def provenance(command: str, seconds: float | None = None, packages=PACKAGES) -> dict:
    """The manifest of one result file (``seconds``: its wall time)."""
    out: dict = {"command": command, "commit": commit(), "versions": versions(packages),
                 "machine": machine()}
    if seconds is not None:
        out["wall_time_s"] = round(float(seconds), 1)
    return out


def command_line(module: str, argv=None) -> str:
    """``python -m <module> <arguments>``: the command a script's results record, ``argv`` its
    arguments (default: the process's)."""
    return " ".join(["python -m", module, *(sys.argv[1:] if argv is None else argv)])


def write_result(out, script: str, argv, seconds: float, results: dict) -> None:
    """``{"manifest", "results"}`` of ``python -m ikgym.benchmarks.perf.<script>`` into ``out``."""
    command = command_line(f"ikgym.benchmarks.perf.{script}", argv)
    doc = {"manifest": provenance(command.strip(), seconds), "results": results}
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, json.dumps(doc, indent=1) + "\n")  # a crash leaves the old file whole
    print(f"wrote {out}")
