"""The peers' published rows: ``ikgym bench`` on the robots mink and pink load, the peers beside
pinv, DC and the Ritz EJ, written with a manifest to ``docs/results/peers.json``.

Run: ``python -m ikgym.benchmarks.studies.peers_results [--out docs/results/peers.json]``
(a few minutes: the baselines' hold runs are part of each bench). Each robot's run is kept whole
in ``rows`` (the reference rows with ``"reference": true``); ``manifest`` has the command, the
commit, the package versions, the machine and the wall time.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from ...fitting.files import write_atomic
from ...ik.peers import SETTINGS
from ..bench import bench
from ..peers import PEER_ROBOTS, PEER_SCENARIOS, PEERS

#: the rows the peers are read beside
REFERENCE = ("pinv", "dc", "ej-ritz")
PACKAGES = ("ikgym", "numpy", "scipy", "mink", "pin-pink", "qpsolvers", "daqp", "pin", "mujoco")
#: the row fields kept (the figures and what a failed or limit-breaking run says)
FIELDS = ("robot", "method", "final_error", "time_to_1e-3", "leakage_mean", "leakage_max",
          "repeatability_drift_1", "repeatability_drift_K", "cycles_completed",
          "cycle_tracking_max", "cycle_leakage_mean", "cycle_end_task_error", "ik_limits_kept",
          "cycle_limits_kept", "ik_failed", "cycle_failed", "hold_ee_displacement",
          "pareto", "seconds")


def _versions() -> dict:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def _commit() -> str:
    here = Path(__file__).resolve().parent
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=here, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return sha + ("-dirty" if dirty.strip() else "")


def collect(robots=PEER_ROBOTS, workers: int = 2) -> dict:
    """Run the bench on ``robots`` with the peers and :data:`REFERENCE`; the result file's dict."""
    t0, commit = time.perf_counter(), _commit()  # the code that runs
    methods = list(REFERENCE) + list(PEERS)
    rows, metas = [], {}
    for robot in robots:
        with tempfile.TemporaryDirectory(prefix="ikgym-peers-") as out:
            ranked, meta = bench(robot, methods, out=out, workers=workers, progress=False)
        metas[robot] = {k: meta[k] for k in ("cycles", "quick", "seconds", "ritz_maps")}
        for row in ranked:
            kept = {k: row[k] for k in FIELDS if k in row}
            kept["reference"] = row["method"] in REFERENCE
            rows.append(kept)
    return {
        "manifest": {
            "command": " ".join([Path(sys.executable).name, "-m", __spec__.name
                                 if __spec__ else __name__, *sys.argv[1:]]),
            "commit": commit, "versions": _versions(),
            "machine": {"platform": platform.platform(), "python": platform.python_version(),
                        "processor": platform.processor() or platform.machine(),
                        "cpus": os.cpu_count()},
            "wall_time_s": round(time.perf_counter() - t0, 1),
            "scenarios": list(PEER_SCENARIOS),
            "solver_settings": SETTINGS,
        },
        "bench": metas,
        "rows": rows,
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/results/peers.json")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    data = collect(workers=args.workers)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_atomic(Path(args.out), json.dumps(data, indent=1) + "\n")
    print(f"wrote {len(data['rows'])} rows to {args.out}")


if __name__ == "__main__":
    main()
