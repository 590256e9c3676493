"""Steps per second of the ikgym envs beside Gymnasium's Acrobot-v1, measured in one run.

Run: ``python -m ikgym.benchmarks.env_speed``. Unwrapped envs, zero actions, best of 3 runs.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import ikgym.envs  # noqa: F401  (registers the ids)


def steps_per_second(make, steps: int, repeats: int = 3) -> float:
    best = 0.0
    for _ in range(repeats):
        env = make()
        env.reset(seed=0)
        action = (1 if isinstance(env.action_space, gym.spaces.Discrete)
                  else np.zeros(env.action_space.shape, env.action_space.dtype))
        t0 = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        best = max(best, steps / (time.perf_counter() - t0))
        env.close()
    return best


CASES = (
    ("Acrobot-v1", lambda: gym.make("Acrobot-v1").unwrapped, 5000),
    ("ikgym/Planar3R-v0 ej", lambda: gym.make("ikgym/Planar3R-v0", inverse="ej").unwrapped, 3000),
    ("ikgym/Planar3R-v0 dc", lambda: gym.make("ikgym/Planar3R-v0", inverse="dc").unwrapped, 3000),
    ("ikgym/Puma560-v0 ej", lambda: gym.make("ikgym/Puma560-v0", inverse="ej").unwrapped, 3000),
    ("ikgym/Planar3R-Dynamics-v0 analytic",
     lambda: gym.make("ikgym/Planar3R-Dynamics-v0", inverse="ej").unwrapped, 300),
    ("ikgym/Planar3R-Dynamics-v0 pymunk",
     lambda: gym.make("ikgym/Planar3R-Dynamics-v0", inverse="ej", backend="pymunk").unwrapped,
     300),
)


def main() -> None:
    rates = {name: steps_per_second(make, n) for name, make, n in CASES}
    base = rates["Acrobot-v1"]
    print(f"{'environment':40s} {'steps/s':>9s} {'vs Acrobot':>11s}")
    for name, rate in rates.items():
        print(f"{name:40s} {rate:9.0f} {rate / base:10.2f}x")


if __name__ == "__main__":
    main()
