"""Speed figures for the README: batched models and inverses, and the Ritz fits.

Run: ``python -m ikgym.benchmarks.perf.speed``. Each figure is the best of several repeats (the
machine is shared; the best is the least disturbed); ratios compare figures of one run.
"""

from __future__ import annotations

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

PAPER_SECONDS = 5.0  # the paper's 3R linear fit in Mathematica on a 2.4 GHz PC


def best_of(f, repeats: int = 7) -> float:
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


def fits() -> list[tuple[str, float, FitReport]]:
    """Ritz fits at the sizes that converge to 1e-4 in the coefficients."""
    rows = []
    for label, robot, basis in (("3R linear", planar3r(), "linear"),
                                ("PUMA linear", Puma560(), "linear"),
                                ("PUMA polynomial(2)", Puma560(), "polynomial")):
        report = fit(robot, basis, tol=1e-4)
        fixed = best_of(lambda r=robot, b=basis, rep=report: fit(
            r, b, points=rep.points, rule=rep.rule), 3)
        rows.append((label, fixed, report))
    return rows


def main() -> None:
    N = 10_000
    print(f"3R, N = {N} configurations, best of 7 (ms):")
    res = models_and_inverses(N)
    for name, sec in res.items():
        print(f"  {name:32s} {sec * 1e3:9.2f}")
    print(f"  batched speed-up over a loop: {res['python_loop_estimate'] / res['total']:.0f}x")
    print("\nRitz fits converged to 1e-4 in the coefficients:")
    print(f"  {'fit':20s} {'rule':6s} {'points':>7s} {'adaptive s':>11s} {'final rule s':>13s}"
          f" {'vs paper 5 s':>13s}")
    for label, fixed, rep in fits():
        print(f"  {label:20s} {rep.rule:6s} {rep.points:7d} {rep.seconds:11.3f} {fixed:13.4f}"
              f" {PAPER_SECONDS / fixed:12.0f}x")


if __name__ == "__main__":
    main()
