"""The paper's IK runs (Section 5.2): mean leakage delta along the run for EJ(Ritz), DC, pinv.

Run: ``python -m ikgym.benchmarks.studies.paper_ik``. The runs are the ``ik`` scenario of
``ikgym bench`` (the kinematic environment, q' = -gamma J#(q) (k(q) - y_d), gamma = 0.5,
T = 15 s), so there is one simulation path; this script prints the three inverses side by side
with q(T).
"""

from __future__ import annotations

import numpy as np

from ...robots import make_robot
from ..methods import BASELINES
from ..scenarios import run_scenario

METHODS = ("ej-ritz", "dc", "pinv")


def main() -> None:
    for robot in ("planar3r", "puma560"):
        print(robot)
        print(f"  {'inverse':8s} {'final |e|':>10s} {'mean delta':>11s} {'max delta':>10s}  q(T)")
        for name in METHODS:
            method = BASELINES[name]
            ritz = method.ritz_map(make_robot(robot), 1e-5)
            if ritz is not None:
                print(f"  (Ritz map: c = {np.round(ritz.coefficients[:, 0], 5).tolist()})")
            m, trace = run_scenario("ik", robot, method, ritz, quick=False, cycles=1, seed=0)
            print(f"  {name:8s} {m['final_error']:10.2e} {m['leakage_mean']:11.4e} "
                  f"{m['leakage_max']:10.4e}  {np.round(trace.q[-1], 4).tolist()}")


if __name__ == "__main__":
    main()
