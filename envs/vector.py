"""Native vector envs: N arms stepped in one batched call (Gymnasium 1.x ``VectorEnv``).

>>> import gymnasium as gym, ikgym.envs
>>> envs = gym.make_vec("ikgym/Planar3R-v0", num_envs=4096,
...                    vectorization_mode="vector_entry_point", inverse="ej", task="cycle")

In the pattern of Gymnasium's ``CartPoleVectorEnv``: batched spaces, ``autoreset_mode``
next-step (a row that ended is reset by the following ``step``, which ignores its action and
returns its first observation, reward 0 and neither flag), ``reset(seed=s)`` seeds row i with
s + i, infos as arrays with ``_key`` masks. Row i equals the single env made with the same
arguments and seeded s + i under the same actions. The pymunk backend stays single-env.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..robots import positive_int
from .base import check_actions
from .config import MAX_NUM_ENVS
from .core import ArmCore, DynamicCore, KinematicCore

INFO_KEYS = ("t", "task_error", "leakage", "drift", "cycle", "ee_displacement", "q")


class ArmVectorEnv(VectorEnv):
    """``num_envs`` copies of the single env of the same arguments, stepped together."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}
    Core: type[ArmCore] = ArmCore
    single_action_space: spaces.Box

    def __init__(self, num_envs: int = 1, robot="planar3r", inverse: str = "ej",
                 task: str | None = None, **kwargs):
        if kwargs.get("render_mode") is not None:
            raise ValueError("the vector envs do not render; make a single env to render")
        kwargs.pop("render_mode", None)
        self.num_envs = positive_int(num_envs, "num_envs", maximum=MAX_NUM_ENVS)
        self.core = self.Core(self.num_envs, robot, inverse, task, **kwargs)
        self.single_action_space = spaces.Box(-1.0, 1.0, (self.core.inverse.action_dim,),
                                              np.float32)
        high = self.core.obs_high
        self.single_observation_space = spaces.Box(-high, high, dtype=np.float64)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.render_mode = None
        self._rngs: list[np.random.Generator] | None = None
        self._done = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed=None, options=None):
        N = self.num_envs
        if seed is not None or self._rngs is None:
            if seed is None or isinstance(seed, (int, np.integer)):
                seeds = [None] * N if seed is None else [int(seed) + i for i in range(N)]
            else:
                seeds = list(seed)
                if len(seeds) != N:
                    raise ValueError(f"seed must be an int or a list of {N} seeds (one per "
                                     f"env), got {len(seeds)}")
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
        self.core.reset_rows(range(N), self._rngs, options)
        self._done[:] = False
        info = self.core.info(np.zeros((N, self.core.inverse.action_dim)))
        return self.core.observation(), self._vector_info(info, {}, {}, None)

    def step(self, actions):
        a = check_actions(actions, (self.num_envs, *self.single_action_space.shape), rows=True)
        obs, reward, terminated, truncated, info = self.core.step(a)
        restart = np.flatnonzero(self._done)
        if restart.size:  # next-step autoreset: these rows ended on the previous step
            self.core.reset_rows(restart, self._rngs)
            fresh = self.core.info(np.zeros((self.num_envs, self.core.inverse.action_dim)))
            for key in INFO_KEYS:
                info[key][restart] = fresh[key][restart]
            if "closure_error" in info:
                info["closure_error"][restart] = np.nan
            for key in ("singular", "diverged"):
                for i in restart:
                    info[key].pop(int(i), None)
            obs = self.core.observation()
            reward[restart] = 0.0
            terminated[restart] = truncated[restart] = False
        self._done = terminated | truncated
        return obs, reward, terminated, truncated, self._vector_info(
            info, info["singular"], info["diverged"], info.get("closure_error"))

    def _vector_info(self, info, singular, diverged, closure) -> dict:
        everywhere = np.ones(self.num_envs, dtype=bool)
        out = {}
        for key in INFO_KEYS:
            out[key], out["_" + key] = info[key], everywhere
        if closure is not None and np.isfinite(closure).any():
            mask = np.isfinite(closure)
            out["closure_error"], out["_closure_error"] = np.where(mask, closure, 0.0), mask
        for key, rows in (("singular", singular), ("diverged", diverged)):
            if rows:
                values = np.full(self.num_envs, None, dtype=object)
                mask = np.zeros(self.num_envs, dtype=bool)
                for i, message in rows.items():
                    values[i], mask[i] = message, True
                out[key], out["_" + key] = values, mask
        return out

    def __getattr__(self, name):  # the configuration: robot, inverse, dt, task, ...
        if name == "core" or name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.core, name)

    def __getstate__(self):
        return self.__dict__.copy()

    def __setstate__(self, state):
        self.__dict__.update(state)


class KinematicVectorEnv(ArmVectorEnv):
    """The vector form of :class:`~ikgym.envs.kinematic.KinematicEnv`."""

    Core = KinematicCore


class DynamicVectorEnv(ArmVectorEnv):
    """The vector form of :class:`~ikgym.envs.dynamic.DynamicEnv` (analytic backend)."""

    Core = DynamicCore
