"""The paper's IK runs (Section 5.2): mean leakage delta along the run for EJ(Ritz), DC, pinv.

Run: ``python -m ikgym.benchmarks.paper_ik``.
"""

from __future__ import annotations

import numpy as np

from ..envs.closed_loop import ik_run
from ..fitting import fit
from ..inverses import dynamically_consistent_inverse, pseudo_inverse
from ..robots import Puma560, planar3r

#: (robot, q(0), y_d) of Section 5.2; gamma = 0.5 and T = 15 s for both
SCENARIOS = {
    "planar3r": (planar3r, (np.pi / 6, np.pi / 2, np.pi / 3), (0.0, 1.6)),
    "puma560": (Puma560, (np.pi / 2, np.pi / 2, np.pi / 2, 0.0), (-0.13, 0.2, np.pi / 3)),
}


def inverses_for(robot):
    """The three inverses of Figs. 3-12 as (robot, q) -> J#(q); EJ from the Ritz fit."""
    ritz = fit(robot, "linear", tol=1e-5).map
    return {
        "ej-ritz": lambda r, q: ritz.inverse(r.jacobian(q), q),
        "dc": lambda r, q: dynamically_consistent_inverse(r.jacobian(q), r.inertia(q)),
        "pinv": lambda r, q: pseudo_inverse(r.jacobian(q)),
    }, ritz


def run(name: str):
    make, q0, y_d = SCENARIOS[name]
    robot = make()
    inverses, ritz = inverses_for(robot)
    rows = {}
    for label, inv in inverses.items():
        r = ik_run(robot, inv, q0, y_d, gamma=0.5, T=15.0)
        rows[label] = (r.error[-1], float(np.mean(r.leakage)), float(np.max(r.leakage)), r.q[-1])
    return ritz, rows


def main() -> None:
    for name in SCENARIOS:
        ritz, rows = run(name)
        print(f"{name}: h(q) = {np.round(ritz.coefficients[:, 0], 5).tolist()} . phi(q)")
        print(f"  {'inverse':8s} {'final |e|':>10s} {'mean delta':>11s} {'max delta':>10s}  q(T)")
        for label, (err, mean, mx, qT) in rows.items():
            print(f"  {label:8s} {err:10.2e} {mean:11.4e} {mx:10.4e}  {np.round(qT, 4).tolist()}")


if __name__ == "__main__":
    main()
