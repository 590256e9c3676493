"""The path-conditioned cycle environment: a new closed path every episode, observed by the agent.

:class:`PathCycleEnv` is :class:`ikgym.envs.KinematicEnv` with ``task="cycle"`` whose closed path
comes from ``reset(options={"path": ...})`` (a :class:`~.paths.ClosedPath` or a dict, checked:
degenerate, unreachable or unfollowable paths raise ValueError), from the ``path`` given at
construction, or else is drawn from the training distribution (:class:`~.paths.PathSampler`,
seeded by ``reset(seed=...)``). :class:`PathObservation` appends the path's features
(``FEATURE_POINTS`` points along it, m coordinates each) to what an agent sees of the kinematic
env's observation (no phase), so a policy can map the path to a residual on the Ritz
coefficients; :func:`make_path_env` builds both.
"""

from __future__ import annotations

from typing import Any, cast

import gymnasium as gym
import numpy as np

from ...envs import KinematicEnv
from .closed import FEATURE_POINTS, ClosedPath, PathSampler, parse_path

#: seconds per loop (the bench's triangle: 3 legs of 2 s)
PERIOD = 6.0


class PathCycleEnv(KinematicEnv):
    """Closed-loop IK along a closed path chosen per episode (see the module docstring).

    Arguments beyond :class:`~ikgym.envs.KinematicEnv`'s: ``path`` (fixed path for every
    episode), ``sampler`` (a PathSampler; default: the training families in the paper's region,
    model-level checks), ``period`` (seconds per loop). The task is always ``cycle``. Paths
    are checked by the sampler's criteria (:meth:`~.paths.PathSampler.check`), whatever
    ``inverse`` and ``ritz_map`` the env runs.
    """

    def __init__(self, robot="planar3r", inverse: Any = "ej", *, path=None, sampler=None,
                 period: float = PERIOD, **kwargs):
        kwargs.pop("task", None)
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period must be a positive number of seconds, got {period!r}")
        self.period = float(period)
        kwargs.setdefault("segment_time", self.period / 3)  # three legs per closed loop
        super().__init__(robot, inverse, "cycle", **kwargs)
        self.sampler = sampler or PathSampler(self.robot)
        self._checked: set[ClosedPath] = set()
        if self.sampler.robot.n != self.robot.n or self.sampler.robot.m != self.robot.m:
            raise ValueError("sampler is for another robot")
        self.fixed = None if path is None else self._check(path)
        self.current: ClosedPath | None = None

    def _check(self, path) -> ClosedPath:
        if isinstance(path, ClosedPath) and path in self._checked:
            return path
        found = parse_path(self.robot, self.sampler, path)
        self._checked.add(found)
        return found

    def reset(self, *, seed=None, options=None):
        gym.Env.reset(self, seed=seed)  # seeds np_random before the path is drawn
        if seed is not None:
            self.sampler.clear()  # the same seed, the same path
        given = (options or {}).get("path")
        if given is not None:
            self.current = self._check(given)
        elif self.fixed is not None:
            self.current = self.fixed
        else:
            self.current = self.sampler.sample(self.np_random)[0]
        given_options = {k: v for k, v in (options or {}).items() if k != "path"}
        reference = self.current.reference(self.core.cycles, self.period)
        obs, info = super().reset(seed=None, options={"q0": np.array(self.current.q0),
                                                      "reference": reference, **given_options})
        info["path"] = self.current.to_dict()
        return obs, info


class PathObservation(gym.ObservationWrapper):
    """(sin q, cos q, e, y_d', path features): the env's observation without the phase t / T
    (as :func:`ikgym.benchmarks.rl.agents.observation_indices`), plus the current path."""

    def __init__(self, env):
        super().__init__(env)
        inner = env.unwrapped
        n, m = inner.robot.n, inner.robot.m
        self.keep = np.arange(2 * n + 2 * m)  # a prefix of the env's observation
        space = env.observation_space
        self.bound = np.full(FEATURE_POINTS * m, inner.TASK_BOUND)
        box = gym.spaces.Box(np.concatenate([space.low[self.keep], -self.bound]),
                             np.concatenate([space.high[self.keep], self.bound]),
                             dtype=space.dtype)
        self.observation_space, self.bounds = box, (box.low, box.high)
        #: the path whose features are in ``_features`` (clipped once per path, not per step)
        self._path: ClosedPath | None = None
        self._features = np.zeros(0)

    @property
    def cycle_env(self) -> PathCycleEnv:
        """The wrapped :class:`PathCycleEnv` (gymnasium types ``unwrapped`` as a plain Env)."""
        return cast(PathCycleEnv, self.env.unwrapped)

    def observation(self, observation):
        path = self.cycle_env.current
        assert path is not None  # reset drew it before observing
        if path is not self._path:
            self._path, self._features = path, np.clip(path.features(), -self.bound, self.bound)
        # the env clipped its observation to the same bounds already
        return np.concatenate((observation[:self.keep.size], self._features))


def make_path_env(robot="planar3r", inverse: Any = "ej", **kwargs) -> PathObservation:
    """A :class:`PathCycleEnv` as an agent sees it (:class:`PathObservation`)."""
    return PathObservation(PathCycleEnv(robot, inverse, **kwargs))
