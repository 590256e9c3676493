"""Seconds per held-out unit: one single path env per (method, path) against the rows of one
vector env per method (:func:`~..rl.heldout.score_rows`), in one run, method by method (each
method's batch, then its single envs), and the largest relative difference of their figures on
the units both computed.

Run: ``python -m ikgym.benchmarks.studies.heldout_speed --out FILE [--paths 64] [--single 4]``
(the single-env side runs ``--single`` paths of each method; the load average is recorded).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from ...fitting.files import write_atomic
from ..paths.chart import RESIDUAL_BOX, ResidualChart
from ..paths.planner import env_leakage, env_leakages
from ..rl.heldout import HeldoutMethod, baselines, score_rows, score_unit, test_set_for

FIELDS = ("leakage", "drift_K", "closure_1", "margin")


def methods_for(robot: str) -> list[HeldoutMethod]:
    """The baselines without the planner, and one chart method (residuals drawn in the box)."""
    base, _ = baselines(robot)
    ritz = next(m for m in base if m.name == "ej-ritz").ritz
    assert ritz is not None
    from ...fitting import AugmentingMap

    k = ResidualChart(AugmentingMap.from_dict(ritz), RESIDUAL_BOX[robot]).k
    z = np.random.default_rng(0).uniform(-0.5, 0.5, (4096, k))
    return [m for m in base if m.kind != "planner"] + [HeldoutMethod(
        "chart", "chart", ritz=ritz, kappa=RESIDUAL_BOX[robot], z=tuple(map(tuple, z)))]


def difference(a: dict, b: dict) -> float:
    worst = 0.0
    for key in FIELDS:
        x, y = a[key], b[key]
        if x is None or y is None:
            assert x is None and y is None, key
            continue
        worst = max(worst, abs(x - y) / max(abs(x), 1e-300))
    assert a["singular"] == b["singular"] and a["cycles"] == b["cycles"]
    return worst


def measure(robot: str, count: int, single: int, cycles: int, folder: Path) -> dict:
    paths, _ = test_set_for(folder, robot, count)
    dicts = [p.to_dict() for p in paths]
    methods = methods_for(robot)
    rows, units, per_method = {}, {}, {}
    for m in methods:
        t = time.perf_counter()
        rows[m.name] = score_rows(robot, m, dicts, cycles)
        t_batch = time.perf_counter() - t
        t = time.perf_counter()
        units[m.name] = [score_unit(robot, m, dicts[i], cycles, i) for i in range(single)]
        t_single = time.perf_counter() - t
        per_method[m.name] = {"batch_seconds_per_unit": t_batch / count,
                              "single_seconds_per_unit": t_single / single,
                              "speedup": (t_single / single) / (t_batch / count)}
    batch_seconds = sum(v["batch_seconds_per_unit"] * count for v in per_method.values())
    single_seconds = sum(v["single_seconds_per_unit"] * single for v in per_method.values())
    worst = max(difference(u, rows[name][i]) for name, us in units.items()
                for i, u in enumerate(us))
    # the planner's env evaluations: z = 0 and three candidates on one cycle of each path
    planner = next(m for m in baselines(robot)[0] if m.kind == "planner")
    from ...fitting import AugmentingMap

    assert planner.ritz is not None and planner.kappa is not None
    chart = ResidualChart(AugmentingMap.from_dict(planner.ritz), planner.kappa)
    zs = [np.zeros(chart.k)] + list(np.random.default_rng(1).uniform(-0.5, 0.5, (3, chart.k)))
    t = time.perf_counter()
    one = [[env_leakage(robot, chart, p, z) for z in zs] for p in paths[:single]]
    planner_single = time.perf_counter() - t
    t = time.perf_counter()
    many = [env_leakages(robot, chart, p, zs) for p in paths[:single]]
    planner_batch = time.perf_counter() - t
    same = bool(np.array_equal(np.array(one), np.array(many)))
    return {"paths": count, "cycles": cycles, "methods": len(methods),
            "batch": {"units": count * len(methods), "seconds": round(batch_seconds, 3),
                      "seconds_per_unit": batch_seconds / (count * len(methods))},
            "single": {"units": single * len(methods), "seconds": round(single_seconds, 3),
                       "seconds_per_unit": single_seconds / (single * len(methods))},
            "speedup": (single_seconds / (single * len(methods)))
            / (batch_seconds / (count * len(methods))),
            "max_relative_difference": worst, "per_method": per_method,
            "planner_env_evaluations": {"paths": single, "evaluations_per_path": len(zs),
                                        "single_seconds": round(planner_single, 3),
                                        "batch_seconds": round(planner_batch, 3),
                                        "identical": same}}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="the JSON file to write")
    parser.add_argument("--paths", type=int, default=64, help="test paths per method (batch)")
    parser.add_argument("--single", type=int, default=4,
                        help="test paths per method on the single-env side")
    parser.add_argument("--cycles", type=int, default=3, help="closed cycles per path")
    parser.add_argument("--folder", default="docs/results", help="where the test sets are")
    parser.add_argument("--robots", default="planar3r,puma560", help="comma-separated robots")
    args = parser.parse_args(argv)
    if not (1 <= args.single <= args.paths <= 4096 and 1 <= args.cycles <= 100):
        raise SystemExit("need 1 <= --single <= --paths <= 4096 and 1 <= --cycles <= 100")
    result: dict = {"load_average_before": os.getloadavg()}
    for robot in args.robots.split(","):
        result[robot] = measure(robot, args.paths, args.single, args.cycles, Path(args.folder))
        print(robot, json.dumps(result[robot]), flush=True)
    result["load_average_after"] = os.getloadavg()
    write_atomic(Path(args.out), json.dumps(result, indent=1) + "\n")
    return result


if __name__ == "__main__":
    main()
