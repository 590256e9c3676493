"""The planner's gap to a dense search in its own box, before and after the fix (3R).

``python -m ikgym.benchmarks.studies.planner_gap --paths 6`` on the first validation paths
(:data:`~ikgym.benchmarks.paths.closed.VALIDATION_SEED`, never a test set) that the linear Ritz
map follows, each scored by the quasi-static
surrogate (:func:`~ikgym.benchmarks.paths.planner.quasi_static_leakage`, every 4th step):

* before: the earlier optimiser, L-BFGS-B on c = c* + 0.3 a, a in [-1, 1]^3, whose gradient
  was set to zero whenever any finite-difference probe was infeasible (from a = 0 and two
  random starts), against a 17^3 grid of the same box;
* after: :func:`~ikgym.benchmarks.paths.planner.plan` in the chart (k = 2, box kappa |c*|_F),
  against a 41^2 grid of the chart's box.

gap = (L_method - L_grid) / L_grid (negative: the method beats the grid). Written to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.optimize import minimize

from ...fitting.files import write_atomic
from ...robots import make_robot
from ..paths.chart import chart
from ..paths.closed import VALIDATION_SEED, PathSampler
from ..paths.planner import SINGULAR, plan, quasi_static_leakage, surrogate
from ..rl.generalize import base_map

OLD_SCALE = 0.3


def old_optimiser(robot, ritz, path, starts: int = 3):
    """The earlier per-path optimiser, reproduced: (its surrogate value at its optimum, the
    surrogate of its box)."""
    d = ritz.coefficients.size
    eps = 1e-5

    def L(a):
        c = ritz.coefficients + OLD_SCALE * np.atleast_2d(a).reshape(-1, *ritz.coefficients.shape)
        return quasi_static_leakage(robot, ritz, path, c, newton=4, stride=4)

    def fun(a):
        v = L(np.vstack([a, a + eps * np.eye(d), a - eps * np.eye(d)]))
        if not np.all(np.isfinite(v)):
            return (v[0] if np.isfinite(v[0]) else SINGULAR), np.zeros(d)
        return v[0], (v[1:d + 1] - v[d + 1:]) / (2 * eps)

    rng = np.random.default_rng(0)
    x0s = [np.zeros(d), *rng.uniform(-0.8, 0.8, (starts - 1, d))]
    best = min((minimize(fun, x0, jac=True, method="L-BFGS-B", bounds=[(-1, 1)] * d)
                for x0 in x0s), key=lambda r: r.fun)
    return float(L(np.clip(best.x, -1, 1))[0]), L


def grid(k: int, points: int) -> np.ndarray:
    g = np.linspace(-1, 1, points)
    return np.stack(np.meshgrid(*[g] * k), -1).reshape(-1, k)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--paths", type=int, default=6)
    p.add_argument("--out", default="docs/results/planner_gap.json")
    args = p.parse_args(argv)
    if not 1 <= args.paths <= 64:
        p.error("--paths must be in 1..64")
    robot = make_robot("planar3r")
    ritz = base_map("planar3r", "linear")
    ch = chart("planar3r", ritz)
    paths = PathSampler(robot, ritz, criteria="map").sample(np.random.default_rng(VALIDATION_SEED),
                                                            args.paths)
    rows = []
    for i, path in enumerate(paths):
        t0 = time.perf_counter()
        old, L = old_optimiser(robot, ritz, path)
        t_old = time.perf_counter() - t0
        dense_old = float(np.min(np.concatenate([L(b) for b in np.array_split(grid(3, 17),
                                                                                 8)])))
        t0 = time.perf_counter()
        new = plan(robot, ch, path, measure=False)
        t_new = time.perf_counter() - t0
        dense_new = float(np.min(surrogate(robot, ch, path, 0.05)(grid(ch.k, 41))))
        rows.append({"path": i, "family": path.family, "old": old, "old_grid": dense_old,
                     "gap_before": (old - dense_old) / dense_old, "old_seconds": t_old,
                     "new": new.surrogate, "new_grid": dense_new,
                     "gap_after": (new.surrogate - dense_new) / dense_new,
                     "new_seconds": t_new})
        print(json.dumps(rows[-1]), flush=True)
    summary = {"paths": len(rows),
               "gap_before_max": max(r["gap_before"] for r in rows),
               "gap_before_mean": float(np.mean([r["gap_before"] for r in rows])),
               "gap_after_max": max(r["gap_after"] for r in rows),
               "gap_after_mean": float(np.mean([r["gap_after"] for r in rows])),
               "rows": rows}
    write_atomic(args.out, json.dumps(summary, indent=1) + "\n")
    print({k: v for k, v in summary.items() if k != "rows"})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
