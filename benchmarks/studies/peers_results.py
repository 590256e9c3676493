"""The peers' published rows: ``ikgym bench`` on the robots mink and pink load, the peers beside
pinv, DC and the Ritz EJ, written with a manifest to ``docs/results/peers.json``.

Run: ``python -m ikgym.benchmarks.studies.peers_results [--out docs/results/peers.json]``
(a few minutes: the baselines' hold runs are part of each bench). Each robot's run is kept whole
in ``rows`` (the reference rows with ``"reference": true``); ``limits`` is the Panda's cycle with
one joint limit moved inside the extended Jacobian's path (:func:`limits_study`); ``manifest``
has the command, the commit, the package versions, the machine and the wall time.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ...fitting.files import write_atomic
from ...ik.peers import SETTINGS, urdf_twin
from ...robots import make_robot
from ..bench import bench
from ..methods import BASELINES
from ..peers import PEER_ROBOTS, PEER_SCENARIOS, PEERS, inner_limit
from ..protocol.runner import run_method
from ..provenance import provenance

#: the rows the peers are read beside
REFERENCE = ("pinv", "dc", "ej-ritz")
#: the row fields kept (the figures and what a failed or limit-breaking run says)
FIELDS = ("robot", "method", "final_error", "time_to_1e-3", "leakage_mean", "leakage_max",
          "repeatability_drift_1", "repeatability_drift_K", "cycles_completed",
          "cycle_tracking_max", "cycle_leakage_mean", "cycle_end_task_error", "ik_limits_kept",
          "cycle_limits_kept", "ik_failed", "cycle_failed", "hold_ee_displacement",
          "pareto", "seconds")


def limits_study(robot: str = "panda", cycles: int = 10, cut: float = 0.3) -> dict:
    """The cycle with one joint limit moved inside the extended Jacobian's path
    (:func:`ikgym.benchmarks.peers.inner_limit`): ej-ritz crosses it (it knows no limits); each
    peer runs K cycles under it."""
    arm = make_robot(robot)
    ritz = BASELINES["ej-ritz"].ritz_map(arm, 1e-4)
    j, (lo, hi), q = inner_limit(arm, ritz, cut)
    urdf_limits = urdf_twin(arm)[0].joint_limits
    assert urdf_limits is not None  # a URDF arm always has them

    def violation(path):
        return float(max(np.max(np.maximum(lo - path, path - hi)), 0.0))

    rows = [{"method": "ej-ritz", "limit_violation": violation(q), "cycles": 1}]
    for name, method in PEERS.items():
        out, trace = run_method(method.make(ritz if method.inverse == "ej" else None,
                                            (lo, hi)), "cycle", arm, cycles=cycles)
        kept, failure = out.get("cycle_limits_kept"), out.get("cycle_failed")
        if trace is None:
            raise RuntimeError(f"{name} did not start on {robot}: {failure}")
        rows.append({"method": name, "cycles": int(trace.closures.size),
                     "repeatability_drift_1": float(trace.closures[0])
                     if trace.closures.size else None,
                     "repeatability_drift_K": float(np.linalg.norm(trace.q[-1] - trace.q[0])),
                     "cycle_tracking_max": float(np.max(trace.task_error[1:])),
                     "limits_kept": kept, "limit_violation": violation(trace.q),
                     "failed": failure})
    return {"robot": robot, "joint": urdf_twin(arm)[0].joint_names[j], "joint_index": j,
            "limits": [float(lo[j]), float(hi[j])], "urdf_limits":
            [float(b[j]) for b in urdf_limits], "cut": cut, "rows": rows}


def collect(robots=PEER_ROBOTS, workers: int = 2) -> dict:
    """Run the bench on ``robots`` with the peers and :data:`REFERENCE`; the result file's dict."""
    t0 = time.perf_counter()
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
    command = " ".join([Path(sys.executable).name, "-m",
                        __spec__.name if __spec__ else __name__, *sys.argv[1:]])
    return {
        "manifest": {
            **provenance(command, time.perf_counter() - t0),
            "scenarios": list(PEER_SCENARIOS),
            "solver_settings": SETTINGS,
        },
        "bench": metas,
        "rows": rows,
        "limits": limits_study(),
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
