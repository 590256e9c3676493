"""The paper's quality measure of dynamic consistency, and the null-space projectors."""

from __future__ import annotations

import numpy as np

from . import checks
from .small import transpose as _T


def torque_null_space_projector(J, J_inv) -> np.ndarray:
    """N^T = I_n - J^T J^{\\#T}: maps Gamma_0 to the null-space torque of eq. (5).

    >>> from ikgym.inverses import pseudo_inverse
    >>> J = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
    >>> torque_null_space_projector(J, pseudo_inverse(J))  # torques that oppose on q2, q3
    array([[ 0. ,  0. ,  0. ],
           [ 0. ,  0.5, -0.5],
           [ 0. , -0.5,  0.5]])
    """
    J = checks.jacobian(J)
    J_inv = checks.matrix(J_inv, "J_inv", J.shape[-1], J.shape[-2])
    return np.eye(J.shape[-1]) - _T(J) @ _T(J_inv)


def velocity_null_space_projector(J, J_inv) -> np.ndarray:
    """N = I_n - J^# J: maps a joint velocity into the kernel of J.

    >>> from ikgym.inverses import pseudo_inverse
    >>> J = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
    >>> N = velocity_null_space_projector(J, pseudo_inverse(J))
    >>> bool(np.allclose(J @ N, 0.0)), N @ [0.0, 1.0, 0.0]  # the kernel of J is (0, 1, -1)
    (True, array([ 0. ,  0.5, -0.5]))
    """
    J = checks.jacobian(J)
    J_inv = checks.matrix(J_inv, "J_inv", J.shape[-1], J.shape[-2])
    return np.eye(J.shape[-1]) - J_inv @ J


def leakage(J, M, J_inv) -> np.ndarray:
    """Quality measure of approximation (paper Section 5.2), shape ``(...)``:

    .. math:: \\delta = \\| J M^{-1} (I_n - J^T J^{\\#T}) \\|_F^2 ,

    the end-effector acceleration per unit null-space torque (zero for J^DC#, eq. (8)).

    >>> from ikgym.inverses import pseudo_inverse
    >>> J, M = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]]), np.diag([1.0, 2.0, 3.0])
    >>> print(f"{leakage(J, M, pseudo_inverse(J)):.6f}")  # (1/2 - 1/3)^2 / 2: J^P# leaks
    0.013889
    """
    P = torque_null_space_projector(J, J_inv)
    M = checks.matrix(M, "M", P.shape[-1], P.shape[-1])
    JMinv = _T(np.linalg.solve(M, _T(np.asarray(J, dtype=float))))  # M symmetric
    return np.sum((JMinv @ P) ** 2, axis=(-2, -1))
