"""Lag or drift: the three repeatability figures of every method on the closed cycle.

``repeatability_drift_K`` (|q - q(0)| at the end of K = 10 cycles) mixes two things: a lag behind
the reference that a rest at A lets settle, and null-space drift that stays. This study runs the
bench's cycle with a ``REST`` at A after the cycles (:func:`ikgym.benchmarks.scenarios.metrics`)
and records, per robot and method (the inverses; mink and pink each, not mixed, where they load):
``repeatability_drift_K``, ``repeatability_drift_last`` (the last cycle's |q(KT) - q((K-1)T)|)
and ``repeatability_drift_rest`` (after the rest).

Run: ``python -m ikgym.benchmarks.studies.repeatability [--out docs/results/repeatability.json]``
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from ...fitting.files import write_atomic
from ...robots import make_robot
from ..methods import BASELINES
from ..peers import PEER_ROBOTS, PEERS
from ..protocol.registry import run_unit
from ..provenance import provenance

#: seconds held at A after the cycles (two legs of the cycle's 2 s)
REST = 4.0
CYCLES = 10
ROBOTS = ("planar3r", "puma560", "panda")
FIELDS = ("repeatability_drift_1", "repeatability_drift_K", "repeatability_drift_last",
          "repeatability_drift_rest", "cycle_tracking_max", "cycle_end_task_error",
          "cycles_completed", "cycle_failed")


def rows(robots=ROBOTS) -> list[dict]:
    out = []
    for robot in robots:
        arm = make_robot(robot)
        methods = list(BASELINES.values()) + (list(PEERS.values()) if robot in PEER_ROBOTS
                                               else [])
        for m in methods:
            figures, _ = run_unit("cycle", robot, m, m.ritz_map(arm, 1e-4), False, CYCLES, 0,
                                  rest=REST)
            out.append({"robot": robot, "method": m.name,
                        **{k: figures[k] for k in FIELDS if k in figures}})
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/results/repeatability.json")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    found = rows()
    command = " ".join([Path(sys.executable).name, "-m", __spec__.name if __spec__ else __name__,
                        *(sys.argv[1:] if argv is None else argv)])
    data = {"manifest": {**provenance(command, time.perf_counter() - t0), "cycles": CYCLES,
                         "rest_s": REST},
            "rows": found}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_atomic(Path(args.out), json.dumps(data, indent=1) + "\n")
    print(f"wrote {len(found)} rows to {args.out}")


if __name__ == "__main__":
    main()
