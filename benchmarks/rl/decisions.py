"""Path decisions in batches: an SB3 ``VecEnv`` whose step runs its n rows' decisions at once.

:func:`~.generalize.decision_env` is one decision per episode: a residual z in the chart
(:class:`~.chart.ResidualChart`) held along one closed cycle of a new path, rolled out by a
Python step loop in a :class:`~.path_env.PathCycleEnv`. :class:`DecisionVecEnv` holds n such
decisions as the rows of native vector envs (:mod:`~.batch`: row i on its own path, one env per
kind of reference) and steps every row's whole cycle in one loop of compiled batch steps. Row
i's reward is decision_env's for the same path and z (the cycle's return, clipped at
:data:`~.generalize.RETURN_FLOOR`), its observation the next path's start, and every step ends
every row (``dones`` all true, ``info["terminal_observation"]`` the cycle's last observation).
Paths are drawn from the sampler with the env's own generator (``seed``: SB3's, at the next
reset), so n rows see the same distribution as n single envs, not the same sequence.

``reward="metric"`` rewards the held-out test's own score instead: row i runs the test's unit
(:func:`~..paths.batch.run_rows`: K = :data:`~..protocol.endpoints.CYCLES` cycles at the env's
test step, 0.05 s, under the map c(z)), and a failure by the test's rule
(:func:`~..protocol.endpoints.failed`: not closed to 1e-3 rad, or stopped) earns the floor; a
closed run earns -w_leakage L T, its mean leakage L over the period T on the scale of the
cycle return's leakage term (the Ritz map's median validation path: -5). No value is bootstrapped
from a terminal observation (every row ends, none truncated): it is the decision's start.
"""

from __future__ import annotations

import time

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from ...envs.config import MAX_NUM_ENVS, Integrator
from ...robots import make_robot
from ..paths.batch import Row, kind_groups, make_vector_env, observe, reset_options, run_rows
from ..paths.chart import ResidualChart
from ..paths.closed import ClosedPath, PathSampler
from ..paths.path_env import PERIOD
from ..protocol.endpoints import CYCLES, failed
from . import REWARDS

#: the held-out test's step: the envs' default
TEST_DT = Integrator.dt


class DecisionVecEnv(VecEnv):
    """n episode-mode path decisions per step (module docstring). ``single`` is the
    decision_env the rows reproduce (its spaces are this env's); ``ritz_map``, ``kappa``,
    ``dt``, ``w_leakage`` and ``sampler`` are the ones it was made with; ``reward`` one of
    :data:`REWARDS` (module docstring). ``seconds`` sums the wall time of its resets and
    steps (an evaluation env's cost)."""

    render_mode = None  # the rows do not render

    def __init__(self, n_envs: int, single, robot, ritz_map, sampler: PathSampler,
                 kappa: float, dt: float, w_leakage: float, floor: float,
                 period: float = PERIOD, reward: str = "return"):
        if not (isinstance(n_envs, int) and 1 <= n_envs <= MAX_NUM_ENVS):
            raise ValueError(f"n_envs must be an integer in [1, {MAX_NUM_ENVS}], got {n_envs!r}")
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {', '.join(REWARDS)}, got {reward!r}")
        super().__init__(n_envs, single.observation_space, single.action_space)
        self.obs_shape: tuple[int, ...] = tuple(single.observation_space.shape)
        self.robot, self.sampler, self.period = make_robot(robot), sampler, float(period)
        self.chart = ResidualChart(ritz_map, kappa)
        self.floor, self.reward, self.w_leakage = float(floor), reward, float(w_leakage)
        self.seconds = 0.0
        self.env_kwargs = {"inverse": "ej", "ritz_map": ritz_map, "residual_mode": "episode",
                           "residual_scale": self.chart.env_scale(), "dt": dt,
                           "w_leakage": w_leakage}
        self.rng = np.random.default_rng()
        self.paths: list[ClosedPath] = []
        self._starts = np.zeros((n_envs, *self.obs_shape), dtype=single.observation_space.dtype)
        self.actions = np.zeros((n_envs, self.chart.k))

    # -- the rows ------------------------------------------------------------------------------
    def _observe_starts(self) -> np.ndarray:
        """Draw a new path per row; their start observations (n, obs)."""
        # candidates checked in batches of the rows' count: the checks are vectorised over paths
        self.paths = self.sampler.sample(self.rng, self.num_envs, max(16, self.num_envs))
        obs = np.zeros((self.num_envs, *self.obs_shape))
        for index in self._groups().values():
            paths = [self.paths[i] for i in index]
            env = make_vector_env(self.robot, len(index), 1, self.period, **self.env_kwargs)
            o, _ = env.reset(seed=0, options=reset_options(paths, 1, self.period))
            obs[index] = observe(env, o, paths)
            env.close()
        self._starts = obs.astype(self.observation_space.dtype)
        return self._starts.copy()

    def _groups(self) -> dict[str, list[int]]:
        return kind_groups(self.paths)

    def decide(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[dict]]:
        """Every row's cycle under its z (n, k): (clipped returns, last observations, infos)."""
        # as ChartAction: z clipped to the box, the env action in float32
        z = np.clip(np.asarray(z, dtype=float), -1.0, 1.0)
        if self.reward == "metric":
            return self._metric(z)
        a = self.chart.action(z).astype(np.float32)
        returns = np.zeros(self.num_envs)
        last = np.zeros((self.num_envs, *self.obs_shape))
        steps = np.zeros(self.num_envs, dtype=int)
        for index in self._groups().values():
            paths = [self.paths[i] for i in index]
            env = make_vector_env(self.robot, len(index), 1, self.period, **self.env_kwargs)
            obs, _ = env.reset(seed=0, options=reset_options(paths, 1, self.period))
            total, live = np.zeros(len(index)), np.ones(len(index), dtype=bool)
            count = np.zeros(len(index), dtype=int)
            final = np.zeros((len(index), *self.obs_shape))
            while live.any():
                obs, reward, terminated, truncated, _ = env.step(a[index])
                total += np.where(live, reward, 0.0)
                count += live
                done = (terminated | truncated) & live
                if done.any():  # the features are Python work per row: only where a row ends
                    final[done] = observe(env, obs, paths)[done]
                live &= ~done
            env.close()
            returns[index], last[index], steps[index] = total, final, count
        infos = [{"env_steps": int(s)} for s in steps]
        return np.maximum(returns, self.floor), last.astype(self.observation_space.dtype), infos

    def _metric(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[dict]]:
        """The held-out unit of every row under c(z), the map the test scores an agent's z by
        (:func:`~.heldout.agent_map`); (rewards, start observations, infos)."""
        units = run_rows(self.robot, [Row(p, self.chart.map(zi)) for p, zi in
                                      zip(self.paths, z, strict=True)], CYCLES,
                         base=self.chart.ritz, period=self.period)
        T = self.period
        rewards = np.array([self.floor if failed(u) else
                            max(-self.w_leakage * u["leakage"] * T, self.floor) for u in units])
        infos = [{"env_steps": CYCLES * int(round(T / TEST_DT)), "failed": failed(u),
                  "leakage": u["leakage"]} for u in units]
        return rewards, self._starts.copy(), infos

    # -- VecEnv ----------------------------------------------------------------------------------
    def reset(self):
        t0 = time.perf_counter()
        try:
            return self._reset()
        finally:
            self.seconds += time.perf_counter() - t0

    def _reset(self):
        if self._seeds[0] is not None:
            self.rng = np.random.default_rng(self._seeds[0])
            self.sampler.clear()
        self._reset_seeds()
        return self._observe_starts()

    def step_async(self, actions) -> None:
        self.actions = np.asarray(actions)

    def step_wait(self):
        t0 = time.perf_counter()
        rewards, last, infos = self.decide(self.actions)
        for info, final in zip(infos, last, strict=True):
            info["terminal_observation"] = final
        starts = self._observe_starts()
        self.seconds += time.perf_counter() - t0
        return starts, rewards.astype(np.float32), np.ones(self.num_envs, dtype=bool), infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name, indices=None):
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name, value, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        return [getattr(self, method_name)(*method_args, **method_kwargs)
                for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._get_indices(indices)]
