"""The inverse itself as the policy's choice: a per-step blend of two right inverses of J.

A convex combination of right inverses of J is again one: J (alpha A + (1 - alpha) B) = alpha I
+ (1 - alpha) I = I. The environments' ``inverse="blend"`` with ``blend=BLEND`` makes the
Jacobian inverse

.. math:: J^{\\#} = \\alpha\\, J^{E\\#} + (1 - \\alpha)\\, J^{DC\\#}, \\qquad \\alpha = (a + 1) / 2,

with a in [-1, 1] the action (SB3's box; alpha in [0, 1]), so an agent can trade repeatability
(the extended Jacobian of the env's Ritz map, alpha = 1) for zero leakage (the dynamically
consistent inverse, alpha = 0) from the state and the path, step by step. Since the DC inverse
leaks nothing (eq. (8)), J M^-1 (I - J^T J^#T) = alpha J M^-1 (I - J^T J^E#T): the blend's
leakage is exactly alpha^2 times the extended Jacobian's.

:class:`RepeatabilityTerm` is the other step-mode agent's reward: a state-dependent residual
on the Ritz coefficients, charged at every step for leaving the level set of the Ritz map.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

#: the envs' ``inverse="blend"`` with these two inverses: w = (1 + a) / 2 is the weight of the
#: second, so alpha = w is the extended Jacobian's share
BLEND = ("dc", "ej")


def blend_kwargs() -> dict:
    """The env arguments of the EJ/DC blend: ``make_path_env(robot, **blend_kwargs(), ...)``."""
    return {"inverse": "blend", "blend": BLEND, "residual_mode": "step"}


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
