"""What the kinematic and dynamic single environments share: the N = 1 case of the batched core."""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .core import RENDER_MODES, RESIDUAL_MODES, TASK_BOUND, ArmCore, row_info
from .tasks import Reference

if TYPE_CHECKING:
    from .rendering import ArmRenderer

__all__ = ["PATH_WINDOW", "RESIDUAL_MODES", "ArmEnv", "IKEnv", "SimulationDiverged",
           "check_actions"]

#: steps of end-effector path an env keeps for render(): memory stays flat in any long episode
PATH_WINDOW = 4096


class SimulationDiverged(ArithmeticError):
    """The simulated motion left the bounds of the environment (|q'| > max_speed)."""


def check_actions(action, shape: tuple, rows: bool) -> np.ndarray:
    """``action`` as a float64 array of ``shape``; a ValueError naming the problem (and, for a
    batch, the first bad row) otherwise."""
    raw = np.asarray(action)
    if raw.dtype.kind not in "fiu":
        raise ValueError(f"actions must be real numbers (float), got dtype {raw.dtype}")
    if raw.shape != shape:
        raise ValueError(f"action{'s' if rows else ''} must have shape {shape}, got {raw.shape}")
    a = raw.astype(np.float64)
    # the sum is finite when every entry is (cheaper than isfinite().all()); when it is not
    # (an inf or NaN entry, or finite entries whose sum overflows) the exact test decides
    with np.errstate(over="ignore"):
        total = np.add.reduce(a, axis=None)
    if not math.isfinite(total) and not np.isfinite(a).all():
        if rows:
            i = int(np.flatnonzero(~np.all(np.isfinite(a), axis=-1))[0])
            raise ValueError(f"actions must be finite; row {i} is {raw[i].tolist()!r}")
        raise ValueError(f"action must be finite, got {action!r}")
    return a


class ArmEnv(gym.Env):
    """Base class; see :class:`~ikgym.envs.kinematic.KinematicEnv` for the documentation."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 20}
    Core: type[ArmCore] = ArmCore
    TASK_BOUND = TASK_BOUND
    action_space: spaces.Box

    def __init__(self, robot="planar3r", inverse: str = "ej", task: str | None = None,
                 **kwargs):
        if task is not None:
            kwargs["task"] = task
        self.core = self.Core(1, robot, inverse, **kwargs)
        self.render_mode = self.core.render_mode
        self.action_space = spaces.Box(-1.0, 1.0, (self.core.inverse.action_dim,), np.float32)
        high = self.core.obs_high
        self.observation_space = spaces.Box(self.core.obs_low, high, dtype=np.float64)
        self._renderer: ArmRenderer | None = None
        self._needs_reset = True
        self._action = np.zeros((1, self.core.inverse.action_dim))
        self._action_shape = self.action_space.shape
        #: the end-effector positions of the episode's last PATH_WINDOW steps (what render draws)
        self.path: deque[np.ndarray] = deque(maxlen=PATH_WINDOW)

    def __getattr__(self, name):  # the configuration: robot, inverse, dt, gamma, task, ...
        if name == "core" or name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.core, name)

    # -- the state of the one arm -----------------------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        return self.core.q[0]

    @property
    def qd(self) -> np.ndarray:
        return self.core.qd[0]

    @property
    def t(self) -> float:
        return float(self.core.t[0])

    @property
    def reference(self) -> Reference:
        c = self.core
        return Reference(c.waypoints[0], c.segment_time, c.reference_duration)

    # -- gym API --------------------------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.core.reset_rows([0], [self.np_random], options)
        self._needs_reset = False
        self.path.clear()
        self.path.append(self.core.y0[0].copy())
        info = row_info(self.core.info(np.zeros((1, self.core.inverse.action_dim)),
                                       self.core.start_leakage))
        info["engine"] = self.core.engine  # "numba" or "numpy", for the whole episode
        return self.core.observation()[0], info

    def step(self, action):
        if self._needs_reset:
            raise gym.error.ResetNeeded("call reset() before step(): the episode has ended "
                                        "or not begun")
        a = self._action  # the kernel's (1, d) float64 row, refilled each step
        if (type(action) is np.ndarray and action.shape == self._action_shape
                and action.dtype.kind == "f" and math.isfinite(sum(action.tolist()))):
            a[0] = action  # the common case, checked without a numpy reduction
        else:  # anything else is checked in full, with the error naming the problem
            a[0] = check_actions(action, self.action_space.shape, rows=False)
        obs, reward, terminated, truncated, info = self.core.step_one(a)
        if not terminated:
            self.path.append(self.core.y[0].copy())  # a copy: a view keeps the whole array
        self._needs_reset = terminated or truncated
        return obs, reward, terminated, truncated, info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode=...")
            return None
        if self._renderer is None:
            from .rendering import ArmRenderer

            self._renderer = ArmRenderer(self.robot, self.render_mode)
        frame = self._renderer.draw(self.q, self.reference(self.t)[0], np.array(self.path))
        return frame if self.render_mode == "rgb_array" else None

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)


#: the former name of :class:`ArmEnv`
IKEnv = ArmEnv
