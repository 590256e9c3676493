"""Speed figures for the README: batched models and inverses, and the Ritz fits.

Run: ``python -m ikgym.benchmarks.perf.speed [--out docs/results/core-speed.json]``. Each
figure is the best of several repeats (the machine is shared; the best is the least disturbed);
ratios compare figures of one run. ``--out`` writes both tables (``models``, ``fits``: columns
and rows) with the command, commit, versions, machine and wall time.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from ...fitting import FitReport, fit
from ...inverses import (
    dynamically_consistent_frame,
    dynamically_consistent_inverse,
    null_space_basis,
)
from ...robots import Puma560, planar3r
from ..provenance import write_result

PAPER_SECONDS = 5.0  # the paper's 3R linear fit in Mathematica on a 2.4 GHz PC


def best_of(f, repeats: int = 15) -> float:
    f()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def models_and_inverses(N: int = 10_000) -> dict:
    """jacobian + inertia + dynamically_consistent_inverse + null_space_basis on N configs."""
    robot = planar3r()
    q = np.random.default_rng(0).uniform(0.05, np.pi / 2, (N, 3))

    def pipeline():
        J, M = robot.jacobian(q), robot.inertia(q)
        return dynamically_consistent_inverse(J, M), null_space_basis(J, M)

    parts: dict[str, Callable[[], object]] = {
        "jacobian": lambda: robot.jacobian(q),
        "inertia": lambda: robot.inertia(q),
    }
    J, M = robot.jacobian(q), robot.inertia(q)
    parts["dynamically_consistent_inverse"] = lambda: dynamically_consistent_inverse(J, M)
    parts["null_space_basis"] = lambda: null_space_basis(J, M)
    parts["dynamically_consistent_frame (both)"] = lambda: dynamically_consistent_frame(J, M)
    out = {name: best_of(f) for name, f in parts.items()}
    out["total"] = best_of(pipeline)
    J1, M1 = J[0], M[0]
    loop = best_of(lambda: [(dynamically_consistent_inverse(J1, M1), null_space_basis(J1, M1))
                            for _ in range(200)], 3) / 200 * N
    out["python_loop_estimate"] = loop
    return out


#: the fits timed, with the target for one fit [s]
FITS = (("3R linear", planar3r, "linear", 0.005), ("PUMA linear", Puma560, "linear", 0.05),
        ("PUMA polynomial(2)", Puma560, "polynomial", 0.5))


def fits() -> list[tuple[str, float, FitReport]]:
    """Ritz fits at the sizes that converge to 1e-4 in the coefficients."""
    rows = []
    for label, make, basis, _ in FITS:
        robot = make()
        report = fit(robot, basis, tol=1e-4)
        fixed = best_of(lambda r=robot, b=basis, rep=report: fit(
            r, b, points=rep.points, rule=rep.rule), 7)
        rows.append((label, fixed, report))
    return rows


def tables(N: int = 10_000) -> dict:
    """Both figures as report tables: ``models`` (ms on N configurations of the 3R) and
    ``fits`` (converged to 1e-4; "one fit" a call with the adaptive fit's points and rule)."""
    res = models_and_inverses(N)
    models = [{"operation": name, "ms": sec * 1e3} for name, sec in res.items()
              if name != "python_loop_estimate"]
    loop = res["python_loop_estimate"]
    models.append({"operation": "a Python loop over the configurations (all four)",
                   "ms": loop * 1e3, "vs_batched": loop / res["total"]})
    target = {label: t for label, *_, t in FITS}
    fitted = [{"fit": label, "rule": rep.rule, "points": rep.points,
               "adaptive_s": rep.seconds, "one_fit_s": fixed,
               "vs_paper_5s": PAPER_SECONDS / fixed, "target_s": target[label],
               "met": "met" if fixed <= target[label] else "not met"}
              for label, fixed, rep in fits()]
    return {"configurations": N,
            "models": {"columns": ["operation", "ms", "vs_batched"], "rows": models},
            "fits": {"columns": ["fit", "rule", "points", "adaptive_s", "one_fit_s",
                                 "vs_paper_5s", "target_s", "met"], "rows": fitted}}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m ikgym.benchmarks.perf.speed")
    p.add_argument("--out", help="write the figures as JSON (e.g. docs/results/core-speed.json)")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    results = tables()
    for name in ("models", "fits"):
        columns = results[name]["columns"]
        print("  ".join(columns))
        for row in results[name]["rows"]:
            print("  ".join(f"{row[c]:.4g}" if isinstance(row.get(c), float) else
                            str(row.get(c, "-")) for c in columns))
        print()
    if args.out:
        write_result(args.out, "speed", argv, time.perf_counter() - t0, results)


if __name__ == "__main__":
    main()
