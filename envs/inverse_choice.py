"""The choice of Jacobian inverse as a policy component, and what the action means for it."""

from __future__ import annotations

import numpy as np

from ..fitting import AugmentingMap, Linear, fit
from ..inverses import (
    damped_least_squares,
    dynamically_consistent_inverse,
    extended_jacobian_inverse,
    full_row_rank,
    pseudo_inverse,
)
from ..robots import Manipulator

INVERSES = ("ej", "dc", "pinv", "dls")


class InverseChoice:
    """J#(q) for one of :data:`INVERSES`, steered by a normalised action a in [-1, 1]^d.

    * ``"ej"``: the extended Jacobian inverse of h(q) = (c* + residual_scale a)^T phi(q), c* the
      Ritz baseline (``ritz_map``, fitted at construction when not given); a has p s entries.
      The zero action is exactly the Ritz baseline, and any action keeps J# an extended inverse.
    * ``"dc"``, ``"pinv"``, ``"dls"``: the plain inverse; a (n entries) is a null-space term
      scaled by ``null_scale``: a velocity (I - J# J) a in the kinematic envs, a torque
      (I - J^T J#^T) a in the dynamic envs. The zero action is the plain inverse.
    """

    def __init__(self, name: str, robot: Manipulator, ritz_map: AugmentingMap | str | None = None,
                 residual_scale: float = 0.1, null_scale: float = 1.0, damping: float = 0.05,
                 basis: str = "linear", degree: int = 2):
        if name not in INVERSES:
            raise ValueError(f"unknown inverse {name!r}; choose one of {', '.join(INVERSES)}")
        for label, value in (("residual_scale", residual_scale), ("null_scale", null_scale),
                             ("damping", damping)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{label} must be a positive number, got {value!r}")
        self.name, self.robot = name, robot
        self.residual_scale, self.null_scale, self.damping = residual_scale, null_scale, damping
        self.map, self._cache_key = None, None
        self._Jbar, self._rhs = np.zeros((robot.n, robot.n)), np.zeros(robot.n)
        if name == "ej":
            if isinstance(ritz_map, str):
                ritz_map = AugmentingMap.load(ritz_map)
            self.map = ritz_map if ritz_map is not None else fit(robot, basis, degree=degree,
                                                                 tol=1e-4).map
            if self.map.n != robot.n or self.map.s != robot.s:
                raise ValueError(
                    f"ritz_map is for n = {self.map.n}, s = {self.map.s}; the robot has "
                    f"n = {robot.n}, s = {robot.s}"
                )
            self.action_dim = self.map.coefficients.size
        else:
            self.action_dim = robot.n

    def coefficients(self, a) -> np.ndarray:
        """c* + residual_scale a, shape (p, s) (``"ej"`` only)."""
        return self.map.coefficients + self.residual_scale * np.reshape(
            a, self.map.coefficients.shape)

    def Dh(self, q, a) -> np.ndarray:
        """Dh(q) = c^T D phi(q) for c = c* + residual_scale a; constant for the linear basis."""
        key = a.tobytes()
        if key != self._cache_key:  # one action per env step: form c (and Dh) once per step
            c = self.coefficients(a)
            self._cache_key, self._c = key, c
            self._Dh = c.T if isinstance(self.map.basis, Linear) else None
        return self._Dh if self._Dh is not None else self._c.T @ self.map.basis.jacobian(q)

    def matrix(self, q, J, M, a) -> np.ndarray:
        """J#(q), shape (n, m).

        The inner loop forms it by one or two LAPACK calls on the (valid) model arrays; where
        the result blows up, the validated ``ikgym.inverses`` function is called instead, which
        raises with the smallest singular value.
        """
        if self.name == "ej":  # eq. (3): first m columns of [J; Dh]^-1
            Jinv = np.linalg.inv(np.concatenate([J, self.Dh(q, a)]))[:, : self.robot.m]
        elif self.name == "dc":  # M^-1 J^T (J M^-1 J^T)^-1
            MinvJt = np.linalg.solve(M, J.T)
            Jinv = np.linalg.solve(J @ MinvJt, MinvJt.T).T
        elif self.name == "pinv":  # J^T (J J^T)^-1
            Jinv = np.linalg.solve(J @ J.T, J).T
        else:
            return damped_least_squares(J, self.damping)
        if not np.abs(Jinv).max() < 1e6:  # also catches NaN
            return self._checked(q, J, M, a)
        return Jinv

    def _checked(self, q, J, M, a) -> np.ndarray:
        if self.name == "ej":
            return extended_jacobian_inverse(J, self.Dh(q, a))
        if self.name == "dc":
            return dynamically_consistent_inverse(J, M)
        return pseudo_inverse(J)

    def leakage(self, q, J, M, a) -> float:
        """The paper's delta = |J M^-1 (I - J^T J#^T)|_F^2 of the inverse in use (0 for "dc")."""
        Jinv = self.matrix(q, J, M, a)
        JMinv = np.linalg.solve(M, J.T).T
        return float(np.sum((JMinv - (JMinv @ J.T) @ Jinv.T) ** 2))

    def velocity(self, q, J, v, a) -> np.ndarray:
        """Joint velocity for task velocity v: J# v, plus the null-space term for non-EJ."""
        if self.name == "ej":  # [J; Dh] q' = [v; 0]: one solve, no inverse formed
            m = self.robot.m
            self._Jbar[:m], self._Jbar[m:], self._rhs[:m] = J, self.Dh(q, a), v
            qd = np.linalg.solve(self._Jbar, self._rhs)
            if not qd @ qd < 1e12:  # also catches NaN: then say why, with sigma_min
                full_row_rank(self._Jbar, "extended Jacobian [J; Dh]")
            return qd
        M = self.robot._inertia(q) if self.name == "dc" else None
        Jinv = self.matrix(q, J, M, a)
        return Jinv @ v + self.null_scale * (a - Jinv @ (J @ a))

    def null_torque(self, J, Jinv, gamma0, a) -> np.ndarray:
        """(I - J^T J#^T) (Gamma_0 + null_scale a); the action adds torque only for non-EJ."""
        g = gamma0 if self.name == "ej" else gamma0 + self.null_scale * np.asarray(a)
        return g - J.T @ (Jinv.T @ g)
