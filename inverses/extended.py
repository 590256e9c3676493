"""The extended Jacobian inverse (paper eq. (3))."""

from __future__ import annotations

import numpy as np

from . import checks
from .checks import RCOND


def extended_jacobian(J, Dh) -> np.ndarray:
    """The square extended Jacobian  J_bar = [J; Dh]  of l = (k, h), shape ``(..., n, n)``.

    >>> extended_jacobian([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]], [[0.0, 1.0, -1.0]])
    array([[ 1.,  0.,  0.],
           [ 0.,  1.,  1.],
           [ 0.,  1., -1.]])
    """
    J = checks.jacobian(J)
    m, n = J.shape[-2:]
    Dh = checks.matrix(Dh, "Dh", n - m, n)
    batch = np.broadcast_shapes(J.shape[:-2], Dh.shape[:-2])
    return np.concatenate([np.broadcast_to(J, batch + J.shape[-2:]),
                           np.broadcast_to(Dh, batch + Dh.shape[-2:])], axis=-2)


def extended_jacobian_inverse(J, Dh, rcond: float = RCOND) -> np.ndarray:
    """The m first columns of the inverse extended Jacobian,

    .. math:: J^{E\\#} = \\begin{bmatrix} J \\\\ Dh \\end{bmatrix}^{-1}
              \\Big|_{m \\text{ first columns}},

    a right inverse of J (J J^E# = I_m) that annihilates Dh (Dh J^E# = 0). Raises
    :class:`~ikgym.inverses.exceptions.SingularConfigurationError` at extended (algorithmic)
    singularities, where the rows of Dh fall into the row space of J. J and Dh are each brought to
    unit size (exact powers of two) before the rank test and the solve, so the units of J and of
    h change neither the result nor where it counts as singular.

    >>> J, Dh = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]]), np.array([[0.0, 1.0, -1.0]])
    >>> X = extended_jacobian_inverse(J, Dh)  # h = q2 - q3 held constant
    >>> print(np.round(X, 4) + 0.0)
    [[1.  0. ]
     [0.  0.5]
     [0.  0.5]]
    >>> bool(np.allclose(J @ X, np.eye(2)) and np.allclose(Dh @ X, 0.0))
    True
    """
    J = checks.jacobian(J)
    a = checks.unit_scale(J)  # J and Dh each in unit size: [aJ; cDh]^-1 = [J^E#/a, ...]
    Jbar = extended_jacobian(J * a, Dh)
    m, n = J.shape[-2], Jbar.shape[-1]
    Jbar[..., m:, :] *= checks.unit_scale(Jbar[..., m:, :])
    checks.full_row_rank(Jbar, "extended Jacobian [J; Dh]", rcond)
    return np.linalg.solve(Jbar, np.eye(n)[:, :m]) * a
