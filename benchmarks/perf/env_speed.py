"""Steps per second of the ikgym envs beside Gymnasium's Acrobot-v1, measured in one run.

Run: ``python -m ikgym.benchmarks.perf.env_speed``. Unwrapped envs, zero actions, best of 3 runs.
"""

from __future__ import annotations

import math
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


def pure_python_rk4_floor(steps: int = 20_000) -> float:
    """Microseconds per RK4 step of the 3R extended-Jacobian loop in plain Python floats (unit
    links, eq. (22)'s c, no leakage, observation or Gymnasium overhead): a floor for any
    numpy-free step, to compare with Acrobot's whole step."""
    c = (0.485, -0.064, 0.107)

    def qdot(q, y_d=(0.0, 1.6), gamma=0.5):
        th, cs = 0.0, []
        for qi in q:  # unit links: u(theta_i)
            th += qi
            cs.append((math.cos(th), math.sin(th)))
        x = y = 0.0
        jx, jy = [0.0] * 3, [0.0] * 3
        for k in (2, 1, 0):  # column k of J = sum_{j >= k} u_perp(theta_j)
            x, y = x + cs[k][0], y + cs[k][1]
            jx[k], jy[k] = -y, x
        A = [jx + [-gamma * (x - y_d[0])], jy + [-gamma * (y - y_d[1])], list(c) + [0.0]]
        for i in range(3):  # Gauss-Jordan on [J; Dh | v]
            p = max(range(i, 3), key=lambda r: abs(A[r][i]))
            A[i], A[p] = A[p], A[i]
            for r in range(3):
                if r != i:
                    f = A[r][i] / A[i][i]
                    A[r] = [a - f * b for a, b in zip(A[r], A[i], strict=True)]
        return [A[i][3] / A[i][i] for i in range(3)]

    q, h = [0.5, 1.5, 1.0], 0.05
    t0 = time.perf_counter()
    for _ in range(steps):
        k1 = qdot(q)
        k2 = qdot([a + h / 2 * b for a, b in zip(q, k1, strict=True)])
        k3 = qdot([a + h / 2 * b for a, b in zip(q, k2, strict=True)])
        k4 = qdot([a + h * b for a, b in zip(q, k3, strict=True)])
        q = [a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
             for a, b1, b2, b3, b4 in zip(q, k1, k2, k3, k4, strict=True)]
    return (time.perf_counter() - t0) / steps * 1e6


def main() -> None:
    rates = {name: steps_per_second(make, n) for name, make, n in CASES}
    base = rates["Acrobot-v1"]
    print(f"{'environment':40s} {'steps/s':>9s} {'vs Acrobot':>11s}")
    for name, rate in rates.items():
        print(f"{name:40s} {rate:9.0f} {rate / base:10.2f}x")
    floor = pure_python_rk4_floor()
    print(f"\nAcrobot-v1 step: {1e6 / base:.0f} us; a bare pure-Python RK4 step of the 3R EJ "
          f"loop: {floor:.0f} us")


if __name__ == "__main__":
    main()
