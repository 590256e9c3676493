"""The residual box per robot, from data: where the planner's optima lie in a wide box.

``python -m ikgym.benchmarks.studies.residual_box --robots planar3r,puma560 --paths 16``
plans ``--paths`` training paths (the amortised models' label seed, never the test sets) in the
chart (:class:`~ikgym.benchmarks.paths.chart.ResidualChart`) with a wide box ``--kappa`` and
reports the optima's |z|_inf in units of |c*|_F (kappa |z|_inf): the quantiles from which
:data:`~ikgym.benchmarks.paths.chart.RESIDUAL_BOX` is chosen, and the fraction that sits on the wide
box itself. Written to ``--out`` (JSON).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from ...fitting.files import write_atomic
from ...robots import make_robot
from ..executors import make_executor
from ..paths.chart import ON_BOX, ResidualChart
from ..paths.closed import ClosedPath, PathSampler
from ..paths.planner import plan
from ..rl.generalize import base_map
from ..rl.heldout import LABEL_SEED, fitting_box


def optimum(robot: str, kappa: float, path: dict) -> list[float]:
    chart = ResidualChart(base_map(robot, "linear"), kappa)
    return plan(robot, chart, ClosedPath.from_dict(path), measure=False).z.tolist()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--robots", default="planar3r,puma560")
    p.add_argument("--paths", type=int, default=16)
    p.add_argument("--kappa", type=float, default=4.0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default="docs/results/residual_box.json")
    args = p.parse_args(argv)
    if not 1 <= args.paths <= 256:
        p.error("--paths must be in 1..256")
    result = {}
    for robot in args.robots.split(","):
        t0 = time.perf_counter()
        paths = PathSampler(make_robot(robot), region=fitting_box(robot)).sample(
            np.random.default_rng(LABEL_SEED), args.paths)
        with make_executor("local", args.workers) as pool:
            Z = np.array(list(pool.map(optimum, [(robot, args.kappa, q.to_dict())
                                                 for q in paths])))
        size = args.kappa * np.abs(Z).max(axis=1)
        result[robot] = {"kappa_wide": args.kappa, "paths": args.paths,
                         "quantiles_kappa_units": {f"q{int(q)}": float(np.percentile(size, q))
                                                   for q in (50, 75, 90, 100)},
                         "on_wide_box": float(np.mean(np.abs(Z).max(axis=1) >= ON_BOX)),
                         "seconds": round(time.perf_counter() - t0, 1)}
        print(robot, json.dumps(result[robot]), flush=True)
    write_atomic(args.out, json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
