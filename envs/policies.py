"""Baseline policies with SB3's ``predict`` signature: the plain inverse is the zero action."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces


class ZeroPolicy:
    """The baseline of an inverse (for ``inverse="ej"`` the Ritz fit itself): always action 0.

    ``predict(obs, state=None, episode_start=None, deterministic=True) -> (action, state)``,
    as a stable-baselines3 model, so that baselines and trained agents share one evaluation
    loop (e.g. ``stable_baselines3.common.evaluation.evaluate_policy``).
    """

    def __init__(self, action_space: spaces.Box, label: str = "baseline"):
        if not isinstance(action_space, spaces.Box):
            raise ValueError(f"ZeroPolicy needs a Box action space, got {action_space!r}")
        self.action_space, self.label = action_space, label

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation)
        batch = obs.shape[:-1] if obs.ndim > 1 else ()
        action = np.zeros(batch + self.action_space.shape, dtype=self.action_space.dtype)
        return action, state

    def __repr__(self) -> str:
        return f"ZeroPolicy({self.label!r})"


def baseline_policy(env) -> ZeroPolicy:
    """The baseline policy of an ikgym environment (wrapped or not)."""
    inner = env.unwrapped
    return ZeroPolicy(env.action_space, f"{inner.inverse.name} on {inner.robot!r}")
