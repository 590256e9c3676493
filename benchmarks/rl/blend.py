"""The inverse itself as the policy's choice: a per-step blend of two right inverses of J.

A convex combination of right inverses of J is again one: J (alpha A + (1 - alpha) B) = alpha I
+ (1 - alpha) I = I. :class:`InverseBlend` makes the env's Jacobian inverse

.. math:: J^{\\#} = \\alpha\\, J^{E\\#} + (1 - \\alpha)\\, J^{DC\\#}, \\qquad \\alpha = (a + 1) / 2,

with a in [-1, 1] the action (SB3's box; alpha in [0, 1]), so an agent can trade repeatability
(the extended Jacobian of the env's Ritz map, alpha = 1) for zero leakage (the dynamically
consistent inverse, alpha = 0) from the state and the path, step by step. Since the DC inverse
leaks nothing (eq. (8)), J M^-1 (I - J^T J^#T) = alpha J M^-1 (I - J^T J^E#T): the blend's
leakage is exactly alpha^2 times the extended Jacobian's.

:class:`RepeatabilityTerm` is the other step-mode agent's reward: a state-dependent residual
on the Ritz coefficients, charged at every step for leaving the level set of the Ritz map.

The environments have no ``inverse="blend"`` yet: the wrapper swaps the env's inverse object
for a :class:`BlendChoice` with the same interface (``velocity``, ``leakage``, ``matrix``), so
the env's integrator, reward and infos are unchanged.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from ...inverses import dynamically_consistent_inverse


class BlendChoice:
    """J# = alpha J^E# + (1 - alpha) J^DC#, alpha = (a + 1) / 2, around an "ej" InverseChoice."""

    action_dim = 1

    def __init__(self, ej):
        if ej.name != "ej":
            raise ValueError(f"the blend mixes the extended Jacobian with the DC inverse: wrap an "
                             f"env with inverse='ej', not {ej.name!r}")
        self.ej, self.name, self.map = ej, "blend", ej.map
        self._zero = np.zeros(ej.action_dim)

    @staticmethod
    def alpha(a) -> float:
        return float(np.clip((np.asarray(a, dtype=float).reshape(-1)[0] + 1) / 2, 0.0, 1.0))

    def matrix(self, q, J, M, a) -> np.ndarray:
        al = self.alpha(a)
        J_ej = self.ej.matrix(q, J, M, self._zero)
        if al == 1.0:
            return J_ej
        M = self.ej.robot._inertia(q) if M is None else M
        MinvJt = np.linalg.solve(M, J.T)
        J_dc = np.linalg.solve(J @ MinvJt, MinvJt.T).T
        if not np.abs(J_dc).max() < 1e6:
            J_dc = dynamically_consistent_inverse(J, M)  # raises with sigma_min
        return al * J_ej + (1 - al) * J_dc

    def leakage(self, q, J, M, a) -> float:
        Jinv = self.matrix(q, J, M, a)
        JMinv = np.linalg.solve(M, J.T).T
        return float(np.sum((JMinv - (JMinv @ J.T) @ Jinv.T) ** 2))

    def velocity(self, q, J, v, a) -> np.ndarray:
        return self.matrix(q, J, None, a) @ v


class InverseBlend(gym.Wrapper):
    """An ``inverse="ej"`` kinematic env whose action is the blend a in [-1, 1] (one entry)."""

    def __init__(self, env):
        super().__init__(env)
        inner = env.unwrapped
        if inner.residual_mode != "step":
            raise ValueError("the blend is chosen per step: build the env with "
                             "residual_mode='step'")
        inner.inverse = BlendChoice(inner.inverse)
        inner.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.action_space = inner.action_space


class RepeatabilityTerm(gym.Wrapper):
    """Step mode with an explicit repeatability term: -w |h*(q) - h*(q0)|^2 dt every step.

    h* is the env's Ritz map (c*, the zero residual). On its level set h*(q) = h*(q0) the joints
    are a function of the task point, so closed task paths give closed joint paths; a
    state-dependent residual moves q off it to lower the leakage, and this term charges the
    distance at every step (the env's closure penalty charges only the end of each cycle).
    """

    def __init__(self, env, weight: float = 10.0):
        super().__init__(env)
        if not (np.isfinite(weight) and weight >= 0):
            raise ValueError(f"weight must be a non-negative number, got {weight!r}")
        inner = env.unwrapped
        if inner.residual_mode != "step" or inner.inverse.name != "ej":
            raise ValueError("the repeatability term is for inverse='ej' with "
                             "residual_mode='step'")
        self.weight, self.map, self.dt = float(weight), inner.inverse.map, inner.dt

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.h0 = self.map.h(info["q"])
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        gap = float(np.sum((self.map.h(info["q"]) - self.h0) ** 2))
        info["level_set_gap"] = gap
        return obs, reward - self.weight * gap * self.dt, terminated, truncated, info
