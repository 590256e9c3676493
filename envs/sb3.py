"""A stable-baselines3 ``VecEnv`` over the native vector envs (rl extra, imported lazily).

>>> from ikgym.envs import KinematicVectorEnv
>>> from ikgym.envs.sb3 import SB3VecEnv
>>> venv = SB3VecEnv(KinematicVectorEnv(64, "planar3r", "ej", "cycle"))

SB3 resets a finished env within the same step and hands the last observation over as
``info["terminal_observation"]`` (with ``info["TimeLimit.truncated"]``): Gymnasium's same-step
autoreset, which the adapter switches the native env to and reads ``final_obs`` from.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from ..robots import require_extra
from .vector import ArmVectorEnv


def SB3VecEnv(venv: ArmVectorEnv, indices=None):
    """An SB3 VecEnv stepping all rows of ``venv`` in one call; ``indices`` (optional) selects
    the observation entries the agent sees."""
    require_extra("rl", "stable_baselines3")
    from stable_baselines3.common.vec_env import VecEnv

    class IkgymVecEnv(VecEnv):
        def __init__(self, venv, indices):
            self.venv = venv
            venv.autoreset_mode = AutoresetMode.SAME_STEP
            self.indices = None if indices is None else np.asarray(indices)
            obs_space = venv.single_observation_space
            if self.indices is not None:
                obs_space = spaces.Box(obs_space.low[self.indices], obs_space.high[self.indices],
                                       dtype=obs_space.dtype)
            super().__init__(venv.num_envs, obs_space, venv.single_action_space)
            self._actions, self._seed = None, None

        def _obs(self, obs):
            return obs if self.indices is None else obs[:, self.indices]

        def reset(self):
            seed = self._seed
            self._seed = None
            obs, _ = self.venv.reset(seed=seed)
            return self._obs(obs)

        def step_async(self, actions):
            self._actions = np.asarray(actions, dtype=np.float32).reshape(
                self.venv.action_space.shape)

        def step_wait(self):
            obs, reward, terminated, truncated, info = self.venv.step(self._actions)
            done = terminated | truncated
            infos: list[dict] = [{} for _ in range(self.num_envs)]
            for i in np.flatnonzero(done):
                final = info["final_obs"][i]
                infos[i] = {"terminal_observation": final if self.indices is None
                            else final[self.indices],
                            "TimeLimit.truncated": bool(truncated[i] and not terminated[i])}
            return self._obs(obs), reward.astype(np.float32), done, infos

        def seed(self, seed=None):
            self._seed = seed
            return [None if seed is None else seed + i for i in range(self.num_envs)]

        def close(self):
            self.venv.close()

        def _count(self, indices) -> int:
            # SB3 types _get_indices as an Iterable; it returns a range or the list given
            return len(self._get_indices(indices))  # type: ignore[arg-type]

        def get_attr(self, attr_name, indices=None):
            return [getattr(self.venv, attr_name)] * self._count(indices)

        def set_attr(self, attr_name, value, indices=None):
            setattr(self.venv, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            raise NotImplementedError("the rows of a native vector env share one object")

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * self._count(indices)

        def get_images(self):
            return []

    return IkgymVecEnv(venv, indices)
