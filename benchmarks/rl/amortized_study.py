"""The amortised models' choices on a published test set, scored by the quasi-static surrogate.

``python -m ikgym.benchmarks.rl.amortized_study [robot ...] [--out FILE]`` trains every
``amortized-*`` model (:mod:`~.amortized`) on the published planner labels of
``docs/results/heldout.json`` (the label paths regenerated from their seed and checked to match
in number) and prints, per model, the surrogate leakage of its choices on the published model-
level test set: infeasible paths (the continuation fails or does not close), mean and median
over the others, the median gain over z = 0 (the Ritz map) and the training and inference
times. A check of the models on the surrogate they are trained through, not the held-out score
(that is ``ikgym heldout``).
``--out`` writes the rows (each with its robot) and their provenance as JSON
(``docs/results/amortized-study.json``, the ``amortized`` report block).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ...fitting import AugmentingMap
from ...robots import make_robot
from ..paths.amortized import amortize
from ..paths.chart import chart
from ..paths.closed import PathSampler, load_paths
from ..paths.planner import surrogate
from . import heldout as H


def study(robot: str, results=Path("docs/results")) -> list[dict]:
    published = json.loads((results / "heldout.json").read_text())[robot]
    r = make_robot(robot)
    planner = next(m for m in H.baselines(robot)[0] if m.kind == "planner")
    assert planner.ritz is not None and planner.kappa is not None
    residual_chart = chart(robot, AugmentingMap.from_dict(planner.ritz), planner.kappa)
    train = PathSampler(r, region=H.fitting_box(robot)).sample(
        np.random.default_rng(published["labels"]["seed"]), H.LABEL_PATHS)
    Z = np.array([u["z"] for u in published["labels"]["units"]])
    if len(Z) != len(train):
        raise ValueError(f"{len(Z)} published labels for {len(train)} label paths")
    test = load_paths(results / f"heldout_paths_{robot}.json", robot)
    f = [surrogate(r, residual_chart, p, 0.05) for p in test]
    zero = np.array([fi(np.zeros(residual_chart.k))[0] for fi in f])
    rows = []
    for name, v in amortize(r, residual_chart, train, Z, test).items():
        L = np.array([fi(z)[0] for fi, z in zip(f, v["z"], strict=True)])
        ok, both = np.isfinite(L), np.isfinite(L) & np.isfinite(zero)
        rows.append({"model": name, "infeasible": int((~ok).sum()), "paths": len(test),
                     "mean": float(L[ok].mean()), "median": float(np.median(L[ok])),
                     "gain_median": float(np.median(1 - L[both] / zero[both])),
                     "train_seconds": v["train_seconds"],
                     "infer_seconds_per_path": v["infer_seconds_per_path"]})
    ok = np.isfinite(zero)
    rows.insert(0, {"model": "z = 0 (ej-ritz)", "infeasible": int((~ok).sum()),
                    "paths": len(test), "mean": float(zero[ok].mean()),
                    "median": float(np.median(zero[ok]))})
    return rows


def main(argv=None) -> list[dict]:
    import argparse
    import time

    from ...fitting.files import write_atomic
    from ..provenance import command_line, provenance

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*", default=["planar3r", "puma560"])
    parser.add_argument("--out", help="write the rows and their provenance as JSON")
    parser.add_argument("--against", default="docs/results",
                        help="folder of the heldout.json whose labels are learned (default "
                        "docs/results)")
    args = parser.parse_args(argv)
    start, loads, rows = time.perf_counter(), [os.getloadavg()[0]], []
    for name in args.robots:
        for row in study(name, Path(args.against)):
            rows.append({"robot": name, **row})
            print(json.dumps(rows[-1]), flush=True)
        loads.append(os.getloadavg()[0])
    if args.out:
        command = command_line("ikgym.benchmarks.rl.amortized_study", argv)
        write_atomic(Path(args.out), json.dumps(
            {"rows": rows, "load_average": [min(loads), max(loads)],
             "provenance": provenance(command, time.perf_counter() - start)}, indent=1) + "\n")
    return rows


if __name__ == "__main__":
    main()
