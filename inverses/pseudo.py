"""Right inverses of the Jacobian: J J^# = I_m (all but damped least squares)."""

from __future__ import annotations

import numpy as np

from . import checks
from .checks import RCOND


def _T(a: np.ndarray) -> np.ndarray:
    return np.swapaxes(a, -1, -2)


def pseudo_inverse(J, rcond: float = RCOND) -> np.ndarray:
    """Moore-Penrose inverse of a full-row-rank Jacobian (paper Section 2),

    .. math:: J^{P\\#} = J^T (J J^T)^{-1}.
    """
    J = checks.jacobian(J)
    checks.full_row_rank(J, "J", rcond)
    return _T(np.linalg.solve(J @ _T(J), J))


def weighted_pseudo_inverse(J, G, rcond: float = RCOND) -> np.ndarray:
    """G-weighted right inverse, minimising q'^T G q' subject to J q' = y',

    .. math:: J^{\\#}_G = G^{-1} J^T (J G^{-1} J^T)^{-1},

    computed through the Cholesky factor G = L L^T: with S^T = L^{-1} J^T,
    J^#_G = L^{-T} S^T (S S^T)^{-1}.
    """
    J = checks.jacobian(J)
    G = checks.matrix(G, "G", J.shape[-1], J.shape[-1])
    checks.full_row_rank(J, "J", rcond)
    L = checks.cholesky(G, "G")
    St = np.linalg.solve(L, _T(J))
    return np.linalg.solve(_T(L), _T(np.linalg.solve(_T(St) @ St, _T(St))))


def dynamically_consistent_inverse(J, M, rcond: float = RCOND) -> np.ndarray:
    """Khatib's dynamically consistent inverse (paper Section 3), the M-weighted one:

    .. math:: J^{DC\\#} = M^{-1} J^T (J M^{-1} J^T)^{-1},

    the only generalized inverse for which null-space torques (I - J^T J^{\\#T}) Gamma_0
    produce no end-effector acceleration (eq. (8)).
    """
    try:
        return weighted_pseudo_inverse(J, M, rcond)
    except ValueError as err:
        raise ValueError(str(err).replace("G ", "M ", 1)) from None


def damped_least_squares(J, damping: float) -> np.ndarray:
    """Damped least-squares (Levenberg-Marquardt) inverse, defined at singularities,

    .. math:: J^{DLS} = J^T (J J^T + \\lambda^2 I_m)^{-1}, \\quad \\lambda = \\text{damping}.

    Not a right inverse: J J^DLS = I only as lambda -> 0.
    """
    J = checks.jacobian(J)
    lam = float(damping)
    if not np.isfinite(lam) or lam <= 0:
        raise ValueError(f"damping must be a positive number, got {damping!r}")
    m = J.shape[-2]
    return _T(np.linalg.solve(J @ _T(J) + lam**2 * np.eye(m), J))
