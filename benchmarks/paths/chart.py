"""A well-posed action on the Ritz coefficients: only the directions that change J^E#.

The extended Jacobian inverse J^E# is the first m columns of [J; Dh]^-1. Replacing h by T h for
any invertible s x s matrix T (c -> c T^T) gives [J; T Dh]^-1 = [J; Dh]^-1 diag(I, T^-1), whose
first m columns are the same: J^E# is invariant on the orbit {c T : T in GL(s)} (for s = 1, the
scaling c -> lambda c). A residual a on all p s coefficients therefore has s^2 flat directions,
the tangent space {c* E : E in R^(s x s)} of the orbit at c*. :class:`ResidualChart` removes
them: the residual lives in its orthogonal complement, k = p s - s^2 dimensions,

.. math:: c(z) = c^* + \\kappa \\, \\|c^*\\|_F \\, B z, \\qquad z \\in [-1, 1]^k,

with B (p s, k) an orthonormal basis of that complement and kappa the robot's residual box
(:data:`RESIDUAL_BOX`) relative to the size of c* (so the PUMA's box is set by its own c*).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import gymnasium as gym
import numpy as np
from scipy.linalg import null_space

from ...fitting import AugmentingMap

#: kappa per robot: the residual box relative to |c*|_F, chosen from the planner's optima on
#: training paths in a box twice as wide (benchmarks/studies/residual_box.py; the fraction of
#: held-out optima on the box is reported in heldout.json)
RESIDUAL_BOX = {"planar3r": 4.0, "puma560": 2.0, "panda": 2.0}
#: a planner optimum with |z|_inf above this sits on the box
ON_BOX = 0.999


@dataclass(frozen=True)
class ResidualChart:
    """c(z) = c* + kappa |c*|_F B z on the directions that change J^E# (module docstring)."""

    ritz: AugmentingMap
    kappa: float

    def __post_init__(self):
        if not (np.isfinite(self.kappa) and 0 < self.kappa <= 100):
            raise ValueError(f"residual box kappa must be in (0, 100], got {self.kappa!r}")

    @cached_property
    def B(self) -> np.ndarray:
        """(p s, k): orthonormal, orthogonal to the orbit tangent {c* E} (row-major c); computed
        once (an SVD), read-only."""
        c = self.ritz.coefficients
        p, s = c.shape
        tangent = np.stack([(c[:, [j]] @ np.eye(s)[[i]]).ravel()
                            for i in range(s) for j in range(s)], axis=1)
        B = null_space(tangent.T)
        B.setflags(write=False)
        return B

    @property
    def k(self) -> int:
        return self.B.shape[1]

    @property
    def step(self) -> float:
        """kappa |c*|_F: the coefficient change of a unit z."""
        return self.kappa * float(np.linalg.norm(self.ritz.coefficients))

    def coefficients(self, z) -> np.ndarray:
        """c(z), shape (..., p, s) for z (..., k)."""
        z = np.asarray(z, dtype=float)
        c = self.ritz.coefficients
        return c + self.step * (z @ self.B.T).reshape(z.shape[:-1] + c.shape)

    def map(self, z) -> AugmentingMap:
        """The Ritz map with coefficients c(z) (a single z)."""
        return AugmentingMap(self.ritz.basis, self.coefficients(z), dict(self.ritz.meta))

    def env_scale(self) -> float:
        """The env's residual_scale under which every z in the box is an action in [-1, 1]^d."""
        return self.step * float(np.abs(self.B).sum(axis=1).max())

    def action(self, z) -> np.ndarray:
        """The env action a (residual_scale :meth:`env_scale`) of z: c* + scale a = c(z)."""
        return (np.asarray(z, dtype=float) @ self.B.T) * self.step / self.env_scale()


def chart(robot: str, ritz: AugmentingMap, kappa: float | None = None) -> ResidualChart:
    """The chart of ``robot``'s residual box (:data:`RESIDUAL_BOX`) around ``ritz``."""
    return ResidualChart(ritz, RESIDUAL_BOX[robot] if kappa is None else kappa)


class ChartAction(gym.ActionWrapper):
    """An episode-mode ``"ej"`` env whose action is z in [-1, 1]^k (:class:`ResidualChart`);
    the env must have been made with ``residual_scale=chart.env_scale()``."""

    def __init__(self, env, residual_chart: ResidualChart):
        super().__init__(env)
        inner = env.unwrapped
        if not np.isclose(inner.inverse.residual_scale, residual_chart.env_scale()):
            raise ValueError("make the env with residual_scale=chart.env_scale()")
        self.chart = residual_chart
        self.action_space = gym.spaces.Box(-1.0, 1.0, (residual_chart.k,), np.float32)

    def action(self, action):
        z = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        return self.chart.action(z).astype(np.float32)
