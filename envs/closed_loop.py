"""The paper's closed-loop inverse kinematics (Section 2), integrated with scipy.

.. math:: \\dot q = J^{\\#}(q)\\,(\\dot y_d - \\gamma\\, e), \\qquad e = k(q) - y_d(t).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ..inverses import leakage
from ..robots import Manipulator

#: J# as a function of (robot, q) -> (n, m)
InverseFn = Callable[[Manipulator, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Run:
    t: np.ndarray  #: (T,)
    q: np.ndarray  #: (T, n)
    error: np.ndarray  #: |k(q) - y_d| along the run, (T,)
    leakage: np.ndarray  #: delta(q(t)) of the inverse in use, (T,)


def ik_run(robot: Manipulator, inverse: InverseFn, q0, y_d, gamma: float = 0.5,
           T: float = 15.0, samples: int = 301, rtol: float = 1e-9, atol: float = 1e-11) -> Run:
    """Integrate q' = -gamma J#(q) (k(q) - y_d) from q0 for T seconds (constant target)."""
    y_d = np.asarray(y_d, dtype=float)

    def rhs(_t, q):
        return -gamma * inverse(robot, q) @ (robot.forward(q) - y_d)

    t_eval = np.linspace(0.0, T, samples)
    sol = solve_ivp(rhs, (0.0, T), np.asarray(q0, dtype=float), method="DOP853",
                    t_eval=t_eval, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"IK run failed: {sol.message}")
    q = sol.y.T
    J, M = robot.jacobian(q), robot.inertia(q)
    J_inv = np.stack([inverse(robot, qi) for qi in q])
    err = np.linalg.norm(robot.forward(q) - y_d, axis=-1)
    return Run(t=sol.t, q=q, error=err, leakage=leakage(J, M, J_inv))
