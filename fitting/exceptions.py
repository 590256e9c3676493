"""Typed errors of the Ritz fit."""

from __future__ import annotations

import numpy as np


class IllConditionedError(np.linalg.LinAlgError):
    """The Ritz matrix Q of eq. (21) is (numerically) singular: c* = Q^-1 R is not determined."""

    def __init__(self, condition: float, p: int):
        self.condition, self.p = condition, p
        super().__init__(
            f"the Ritz matrix Q ({p} x {p}) is ill-conditioned (condition number {condition:.3e}); "
            f"use a smaller basis (lower degree or order) or a region where the basis functions "
            f"are not linearly dependent"
        )
