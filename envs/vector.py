"""Native vector envs: N arms stepped in one batched call (Gymnasium 1.x ``VectorEnv``).

>>> import gymnasium as gym, ikgym.envs
>>> envs = gym.make_vec("ikgym/Planar3R-v0", num_envs=4096,
...                    vectorization_mode="vector_entry_point", inverse="ej", task="cycle")

In the pattern of Gymnasium's ``CartPoleVectorEnv``: batched spaces, infos as arrays with
``_key`` masks, ``reset(seed=s)`` seeds row i with s + i, and Gymnasium's three autoreset modes
(``autoreset_mode=``): next-step (the default: a row that ended is reset by the following
``step``, which ignores its action and returns its first observation, reward 0 and neither
flag), same-step (a row that ends is reset in the same ``step``; its last observation and info
are in ``info["final_obs"]`` and ``info["final_info"]``, masked by ``_final_obs`` and
``_final_info``) and disabled (rows that ended are reset by ``reset(options={"reset_mask":
mask})``; stepping one before that is an error). Row i equals the single env made with the same
arguments and seeded s + i under the same actions. The pymunk backend stays single-env.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..robots.validation import positive_int, shown
from .base import check_actions
from .config import MAX_NUM_ENVS
from .core import ArmCore, DynamicCore, KinematicCore, reset_options

INFO_KEYS = ("t", "task_error", "leakage", "drift", "cycle", "ee_displacement", "q")


class ArmVectorEnv(VectorEnv):
    """``num_envs`` copies of the single env of the same arguments, stepped together."""

    #: "autoreset_mode" is the instance's mode; "autoreset_modes" the modes it supports
    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP,
                "autoreset_modes": tuple(AutoresetMode)}
    Core: type[ArmCore] = ArmCore
    single_action_space: spaces.Box

    def __init__(self, num_envs: int = 1, robot="planar3r", inverse: str = "ej",
                 task: str | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP, **kwargs):
        if kwargs.get("render_mode") is not None:
            raise ValueError("the vector envs do not render; make a single env to render")
        kwargs.pop("render_mode", None)
        self.num_envs = positive_int(num_envs, "num_envs", maximum=MAX_NUM_ENVS)
        self.core = self.Core(self.num_envs, robot, inverse, task, **kwargs)
        self.single_action_space = spaces.Box(-1.0, 1.0, (self.core.inverse.action_dim,),
                                              np.float32)
        high = self.core.obs_high
        self.single_observation_space = spaces.Box(self.core.obs_low, high, dtype=np.float64)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.render_mode = None
        self._rngs: list[np.random.Generator] | None = None
        self._done = np.zeros(self.num_envs, dtype=bool)
        self.autoreset_mode = autoreset_mode

    @property
    def autoreset_mode(self) -> AutoresetMode:
        """Gymnasium's autoreset mode of this env (settable; in ``metadata`` too)."""
        return self.metadata["autoreset_mode"]

    @autoreset_mode.setter
    def autoreset_mode(self, mode) -> None:
        names = {m.name.lower(): m for m in AutoresetMode} | {m.value: m for m in AutoresetMode}
        if not isinstance(mode, AutoresetMode):  # "next_step" or Gymnasium's "NextStep"
            if not isinstance(mode, str) or mode not in names:
                raise ValueError(f"unknown autoreset_mode {shown(mode)}; choose one of "
                                 f"{', '.join(names)} (or a gymnasium AutoresetMode)")
            mode = names[mode]
        self.metadata = {**self.metadata, "autoreset_mode": mode}

    def reset(self, *, seed=None, options=None):
        N = self.num_envs
        options = reset_options(options)
        mask = options.pop("reset_mask", None)
        rows = np.arange(N) if mask is None else np.flatnonzero(_reset_mask(mask, N))
        if seed is not None or self._rngs is None:
            if seed is None or isinstance(seed, (int, np.integer)):
                seeds = [None] * N if seed is None else [int(seed) + i for i in range(N)]
            elif isinstance(seed, (list, tuple, np.ndarray)) and np.ndim(seed) == 1 \
                    and len(seed) == N:
                seeds = list(seed)
            else:
                raise ValueError(f"seed must be an int or a list of {N} seeds (one per env), "
                                 f"got {shown(seed)}")
            fresh = [seeding.np_random(s)[0] for s in seeds]
            if self._rngs is None:
                self._rngs = fresh
            for i in rows:
                self._rngs[i] = fresh[i]
        self.core.reset_rows(rows, self._rngs, options)
        self._done[rows] = False
        info = self.core.info(np.zeros((N, self.core.inverse.action_dim)))
        return self.core.observation(), self._vector_info(info, {}, {}, None)

    def step(self, actions):
        a = check_actions(actions, (self.num_envs, *self.single_action_space.shape), rows=True)
        mode = self.autoreset_mode
        if mode == AutoresetMode.DISABLED and self._done.any():
            raise ValueError(f"rows {np.flatnonzero(self._done).tolist()} ended and "
                             f"autoreset_mode is disabled; reset them with "
                             f"reset(options={{'reset_mask': mask}}) before stepping")
        obs, reward, terminated, truncated, info = self.core.step(a)
        singular, diverged = info["singular"], info["diverged"]
        final = None
        restart = self._done if mode == AutoresetMode.NEXT_STEP else terminated | truncated
        restart = np.flatnonzero(restart) if mode != AutoresetMode.DISABLED else restart[:0]
        if restart.size and mode == AutoresetMode.SAME_STEP:  # keep what the step ended on
            final = (obs, self._vector_info(info, singular, diverged, info.get("closure_error")))
        if restart.size:
            self.core.reset_rows(restart, self._rngs)
            fresh = self.core.info(np.zeros((self.num_envs, self.core.inverse.action_dim)))
            info = {**info, **{key: info[key].copy() for key in INFO_KEYS}}
            for key in INFO_KEYS:
                info[key][restart] = fresh[key][restart]
            if "closure_error" in info:
                info["closure_error"] = info["closure_error"].copy()
                info["closure_error"][restart] = np.nan
            singular = {i: v for i, v in singular.items() if i not in set(restart.tolist())}
            diverged = {i: v for i, v in diverged.items() if i not in set(restart.tolist())}
            obs = self.core.observation()
            if mode == AutoresetMode.NEXT_STEP:
                reward[restart] = 0.0
                terminated[restart] = truncated[restart] = False
        self._done = (terminated | truncated) & (mode != AutoresetMode.SAME_STEP)
        out = self._vector_info(info, singular, diverged, info.get("closure_error"))
        if final is not None:
            ended = np.zeros(self.num_envs, dtype=bool)
            ended[restart] = True
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in restart:
                final_obs[i] = final[0][i]
            out.update(final_obs=final_obs, _final_obs=ended, final_info=final[1],
                       _final_info=ended)
        return obs, reward, terminated, truncated, out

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


def _reset_mask(mask, num: int) -> np.ndarray:
    """Gymnasium's ``reset_mask``: a bool array of shape (num,) with at least one True."""
    if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (num,):
        raise ValueError(f"options['reset_mask'] must be a numpy bool array of shape ({num},), "
                         f"got {type(mask).__name__} {getattr(mask, 'dtype', '')} "
                         f"{getattr(mask, 'shape', '')}".rstrip())
    if not mask.any():
        raise ValueError("options['reset_mask'] must select at least one row (one True)")
    return mask


class KinematicVectorEnv(ArmVectorEnv):
    """The vector form of :class:`~ikgym.envs.kinematic.KinematicEnv`."""

    Core = KinematicCore


class DynamicVectorEnv(ArmVectorEnv):
    """The vector form of :class:`~ikgym.envs.dynamic.DynamicEnv` (analytic backend)."""

    Core = DynamicCore
