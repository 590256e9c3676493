"""Typed errors of the inverses: raised instead of returning NaN or inf."""

from __future__ import annotations

import numpy as np


class InverseError(np.linalg.LinAlgError):
    """Base class: an inverse that cannot be formed at some configuration of a batch."""


class SingularConfigurationError(InverseError):
    """A (near-)rank-deficient Jacobian, extended Jacobian or J M^-1 J^T.

    Attributes: ``name`` of the matrix, batch ``index`` of the worst entry, its smallest singular
    value ``sigma_min`` and the ratio ``sigma_min / sigma_max`` that fell below ``rcond``.
    """

    def __init__(self, name: str, index: tuple, sigma_min: float, ratio: float, rcond: float):
        self.name, self.index, self.sigma_min = name, index, sigma_min
        self.ratio, self.rcond = ratio, rcond
        where = f" at batch index {index}" if index else ""
        super().__init__(
            f"{name} is singular{where}: smallest singular value {sigma_min:.3e} "
            f"(sigma_min/sigma_max = {ratio:.3e} < rcond = {rcond:.1e}); move away from the "
            f"singular configuration or use damped_least_squares"
        )


class NotPositiveDefiniteError(InverseError):
    """A weighting or inertia matrix that is not symmetric positive definite."""

    def __init__(self, name: str, index: tuple, eig_min: float):
        self.name, self.index, self.eig_min = name, index, eig_min
        where = f" at batch index {index}" if index else ""
        super().__init__(
            f"{name} must be symmetric positive definite{where}: smallest eigenvalue {eig_min:.3e}"
        )
