"""Right inverses of the Jacobian: J J^# = I_m (all but damped least squares)."""

from __future__ import annotations

import numpy as np

from . import checks, small
from .checks import RCOND
from .small import transpose as _T


def _right_inverse_qr(At: np.ndarray) -> np.ndarray:
    """A^T (A A^T)^{-1} for full-row-rank A, given A^T, through the QR factorisation A^T = Q R:
    A^T (A A^T)^{-1} = Q R^{-T}. Accurate to eps cond(A), where forming A A^T would give
    eps cond(A)^2 (no correct digit left near sigma_min / sigma_max = rcond = 1e-8).
    """
    Q, R = small.qr(At)
    return _T(small.solve_upper(R, _T(Q)))


def pseudo_inverse(J, rcond: float = RCOND) -> np.ndarray:
    """Moore-Penrose inverse of a full-row-rank Jacobian (paper Section 2),

    .. math:: J^{P\\#} = J^T (J J^T)^{-1},

    computed as Q R^{-T} from the QR factorisation J^T = Q R.

    >>> J = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
    >>> print(np.round(pseudo_inverse(J), 4) + 0.0)  # the minimum-norm split of y2 over q2, q3
    [[1.  0. ]
     [0.  0.5]
     [0.  0.5]]
    >>> pseudo_inverse([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    Traceback (most recent call last):
    ...
    ikgym.inverses.exceptions.SingularConfigurationError: J is singular: smallest singular value ...
    """
    J = checks.jacobian(J)
    a = checks.unit_scale(J)  # (a J)^# = J^# / a
    checks.full_row_rank(J * a, "J", rcond, a)
    return _right_inverse_qr(_T(J * a)) * a


def weighted_pseudo_inverse(J, G, rcond: float = RCOND) -> np.ndarray:
    """G-weighted right inverse, minimising q'^T G q' subject to J q' = y',

    .. math:: J^{\\#}_G = G^{-1} J^T (J G^{-1} J^T)^{-1},

    computed through the Cholesky factor G = L L^T: with S^T = L^{-1} J^T,
    J^#_G = L^{-T} S^T (S S^T)^{-1} = L^{-T} Q R^{-T} from the QR factorisation S^T = Q R.

    >>> J = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
    >>> print(np.round(weighted_pseudo_inverse(J, np.diag([1.0, 2.0, 3.0])), 4) + 0.0)
    [[1.  0. ]
     [0.  0.6]
     [0.  0.4]]
    """
    return _weighted_right_inverse(J, G, "G", rcond)


def _weighted_right_inverse(J, G, name: str, rcond: float) -> np.ndarray:
    """G^{-1} J^T (J G^{-1} J^T)^{-1}, with errors naming the weight ``name`` ("G" or "M")."""
    J = checks.jacobian(J)
    G = checks.matrix(G, name, J.shape[-1], J.shape[-1])
    a, b = checks.unit_scale(J), checks.unit_scale(G)  # J^#_G = a (a J)^#_(b G)
    J, G = J * a, G * b
    checks.full_row_rank(J, "J", rcond, a)
    L = checks.cholesky(G, name)
    St = small.solve_lower(L, _T(J))
    return small.solve_upper(_T(L), _right_inverse_qr(St)) * a


def dynamically_consistent_inverse(J, M, rcond: float = RCOND) -> np.ndarray:
    """Khatib's dynamically consistent inverse (paper Section 3), the M-weighted one:

    .. math:: J^{DC\\#} = M^{-1} J^T (J M^{-1} J^T)^{-1},

    the only generalized inverse for which null-space torques (I - J^T J^{\\#T}) Gamma_0
    produce no end-effector acceleration (eq. (8)).

    >>> J = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
    >>> M = np.diag([1.0, 2.0, 3.0])
    >>> X = dynamically_consistent_inverse(J, M)  # the lighter joint 2 takes more of y2
    >>> print(np.round(X, 4) + 0.0)
    [[1.  0. ]
     [0.  0.6]
     [0.  0.4]]
    >>> from ikgym.inverses import leakage
    >>> bool(leakage(J, M, X) < 1e-30)
    True
    """
    return _weighted_right_inverse(J, M, "M", rcond)


def damped_least_squares(J, damping: float) -> np.ndarray:
    """Damped least-squares (Levenberg-Marquardt) inverse, defined at singularities,

    .. math:: J^{DLS} = J^T (J J^T + \\lambda^2 I_m)^{-1}, \\quad \\lambda = \\text{damping}.

    Not a right inverse: J J^DLS = I only as lambda -> 0. Computed from the SVD J = U S V^T as
    V diag(sigma / (sigma^2 + lambda^2)) U^T, so that it stays finite and accurate at any
    damping down to ~1e-300 (J J^T + lambda^2 I is numerically singular at a singular J once
    lambda^2 falls below rounding of ``|J|^2``).

    >>> J = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # singular: y2 cannot move
    >>> print(np.round(damped_least_squares(J, 0.1), 4) + 0.0)
    [[0.9901 0.    ]
     [0.     0.    ]
     [0.     0.    ]]
    """
    J = checks.jacobian(J)
    lam = float(damping)
    if not np.isfinite(lam) or lam <= 0:
        raise ValueError(f"damping must be a positive number, got {damping!r}")
    U, sigma, Vh = np.linalg.svd(J, full_matrices=False)
    h = np.hypot(sigma, lam)  # sigma / (sigma^2 + lam^2) = (sigma / h) / h, no 0/0 on underflow
    return (_T(Vh) * (sigma / h / h)[..., None, :]) @ _T(U)
