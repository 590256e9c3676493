"""What training a path agent costs: seconds per decision and per PPO update.

``python -m ikgym.benchmarks.rl.train_cost [robot ...]`` prints, per robot, the seconds per
decision of :func:`~.generalize.decision_env`'s step loop and of
:class:`~.decisions.DecisionVecEnv` with 1, 8 and 64 rows, and of one PPO update, measured in
this process (one JSON line each, with the load average).
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from ...robots import make_robot, require_extra
from ..paths.chart import RESIDUAL_BOX
from ..paths.closed import PathSampler
from .generalize import base_map, build, decision_env, decision_envs, path_hyperparameters


def measure(robot: str = "planar3r", rows=(1, 8, 64), decisions: int = 256) -> dict:
    """Seconds per decision of decision_env's step loop and of
    :class:`~.decisions.DecisionVecEnv` with each count of ``rows``, and of one PPO update
    (``n_steps`` decisions of the path hyperparameters), in this process."""
    torch = require_extra("rl", "torch")
    torch.set_num_threads(1)
    ritz = base_map(robot, "linear")
    sampler = PathSampler(make_robot(robot), ritz)
    single = decision_env(robot, ritz, sampler, kappa=RESIDUAL_BOX[robot])
    single.reset(seed=0)
    single.step(single.action_space.sample())  # compiles the kernels
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(decisions):
        single.reset()
        single.step(rng.uniform(-1, 1, single.action_space.shape).astype(np.float32))
    out: dict = {"robot": robot, "load_average": os.getloadavg()[0],
                 "single_seconds_per_decision": (time.perf_counter() - t0) / decisions}
    for n in rows:
        venv = decision_envs(robot, ritz, sampler, n)
        venv.seed(0)
        venv.reset()
        steps = max(decisions // n, 1)
        t0 = time.perf_counter()
        for _ in range(steps):
            venv.step(rng.uniform(-1, 1, (n, *venv.action_space.shape)).astype(np.float32))
        out[f"rows_{n}_seconds_per_decision"] = (time.perf_counter() - t0) / (steps * n)
    hp = path_hyperparameters("ppo", robot, "linear")
    hp.pop("n_envs", None)
    model = build("ppo", single, hp, 0)
    model.learn(hp["n_steps"])
    t0 = time.perf_counter()
    model.train()
    out["ppo_update_seconds"] = time.perf_counter() - t0
    out["ppo_update_decisions"] = hp["n_steps"]
    return out


if __name__ == "__main__":  # python -m ikgym.benchmarks.rl.train_cost [robot ...]
    for name in sys.argv[1:] or ["planar3r", "puma560"]:
        print(json.dumps(measure(name)))
