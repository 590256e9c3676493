"""How the held-out planner's choice moves with the rounding of its inputs.

``python -m ikgym.benchmarks.studies.planner_rounding --out FILE [--robots planar3r,puma560]
[--paths 64] [--engine numba]`` plans every path of each robot's published test sets
(:func:`~..paths.planner.plan`, the chart of the linear Ritz map fitted here) twice: with the
map as fitted, and with each of its coefficients moved by one unit in the last place
(``np.nextafter`` towards +inf), as another machine's BLAS may round the fit. The L-BFGS-B
iterates then differ from the first step on, by rounding only. Per set it counts the paths whose
chosen env leakage (one cycle) agrees to 1e-6 relative and lists the others with their spread
over restarts (how many starts reached the best). ``--engine numpy`` plans with the numpy
surrogate instead of the compiled one in the second run (a 1e-14 difference of every value).
The run's provenance is in the file.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from ...fitting import AugmentingMap
from ...fitting.files import write_atomic
from ..executors import make_executor
from ..paths.chart import ResidualChart
from ..paths.closed import ClosedPath, load_paths
from ..paths.planner import AT_BEST, budget, plan
from ..pool import run_units
from ..provenance import command_line, provenance
from ..rl import heldout as H

PUBLISHED = Path(__file__).resolve().parents[2] / "docs" / "results"


def nudged(ritz: dict) -> dict:
    """The map with every coefficient one ulp larger."""
    m = AugmentingMap.from_dict(ritz)
    return AugmentingMap(m.basis, np.nextafter(m.coefficients, np.inf), m.meta).to_dict()


def plan_unit(robot: str, ritz: dict, kappa: float, path: dict, engine: str) -> dict:
    """One path's plan: the choice, its env leakage and the spread. Picklable."""
    found = plan(robot, ResidualChart(AugmentingMap.from_dict(ritz), kappa),
                 ClosedPath.from_dict(path), engine=engine)
    return {"z": found.z.tolist(), "leakage": found.leakage if np.isfinite(found.leakage)
            else None, "spread": found.spread(), "seconds": found.seconds}


def agree(a, b) -> bool:
    if a is None or b is None:
        return a is b
    return abs(a - b) <= AT_BEST * abs(b)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True)
    p.add_argument("--robots", default="planar3r,puma560")
    p.add_argument("--paths", type=int, default=64)
    p.add_argument("--engine", default="numba", choices=("numba", "numpy"))
    p.add_argument("--folder", default=str(PUBLISHED), help="folder of the test sets")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    out: dict = {"budget": budget(), "perturbation": "every Ritz coefficient one ulp larger"
                 + ("" if args.engine == "numba" else ", the numpy surrogate"), "robots": {}}
    with make_executor("local", args.workers, None) as runner:
        for robot in [r for r in args.robots.split(",") if r]:
            method = H.planner_method(robot)
            assert method.ritz is not None and method.kappa is not None
            for name in H.TEST_SETS:
                suffix = "" if name == "model" else f"_{name}"
                paths = load_paths(Path(args.folder) / f"heldout_paths_{robot}{suffix}.json",
                                   robot)[: args.paths]
                jobs = [(plan_unit, (robot, ritz, method.kappa, q.to_dict(), engine))
                        for ritz, engine in ((method.ritz, "numba"),
                                             (nudged(method.ritz), args.engine))
                        for q in paths]
                units = run_units(runner, jobs, False, f"{robot} {name}")
                first, second = units[: len(paths)], units[len(paths):]
                moved = [{"path": i, "leakage": a["leakage"], "perturbed": b["leakage"],
                          "at_best": a["spread"]["at_best"],
                          "at_best_perturbed": b["spread"]["at_best"]}
                         for i, (a, b) in enumerate(zip(first, second, strict=True))
                         if not agree(b["leakage"], a["leakage"])]
                rel = [abs(b["leakage"] - a["leakage"]) / abs(a["leakage"])
                       for a, b in zip(first, second, strict=True)
                       if a["leakage"] and b["leakage"] is not None]
                single = [i for i, a in enumerate(first) if a["spread"]["at_best"] <= 1]
                out["robots"].setdefault(robot, {})[name] = {
                    "paths": len(paths), "agree": len(paths) - len(moved),
                    "max_relative_difference_of_the_agreeing": max(
                        (r for r in rel if r <= AT_BEST), default=0.0),
                    "moved": moved, "single_start_paths": single}
                print(f"{robot} {name}: {len(paths) - len(moved)} of {len(paths)} agree to "
                      f"{AT_BEST:g}; moved {[m['path'] for m in moved]}; the best reached by "
                      f"one start only on {single}", flush=True)
    command = command_line("ikgym.benchmarks.studies.planner_rounding", argv)
    out["provenance"] = provenance(command, time.perf_counter() - t0)
    write_atomic(Path(args.out), json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
