"""Steps per second of the ikgym envs beside Gymnasium's Acrobot-v1 and CartPoleVectorEnv.

Run: ``python -m ikgym.benchmarks.perf.env_speed`` (about a minute). Prints, from one run:
single-env steps/s of every id and inverse (unwrapped, zero actions, resets included, best of
``REPEATS``); native vector-env steps/s at N = 1, 64, 1024, 4096 beside CartPoleVectorEnv; and
the latency of the first and of later ``gym.make`` / ``gym.make_vec`` calls. Compilation (numba,
cached on disk) is warmed up before timing.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

from ikgym.envs import ENV_IDS, INVERSES

REPEATS = 2
SIZES = (1, 64, 1024, 4096)


def zero_action(space):
    return 1 if isinstance(space, gym.spaces.Discrete) else np.zeros(space.shape, space.dtype)


def single_rate(env_id: str, steps: int, **kwargs) -> float:
    env = gym.make(env_id, **kwargs).unwrapped
    a = zero_action(env.action_space)
    best = 0.0
    for _ in range(REPEATS + 1):  # the first round warms up
        env.reset(seed=0)
        t0 = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        best = max(best, steps / (time.perf_counter() - t0))
    env.close()
    return best


def vector_rate(make, num: int, seconds: float = 0.5) -> float:
    env = make(num)
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, env.action_space.dtype)
    if isinstance(env.single_action_space, gym.spaces.Discrete):
        a = np.ones(num, dtype=env.action_space.dtype)
    env.step(a)
    best = 0.0
    for _ in range(REPEATS):
        steps, t0 = 0, time.perf_counter()
        while steps == 0 or time.perf_counter() - t0 < seconds:
            env.step(a)
            steps += 1
        best = max(best, steps * num / (time.perf_counter() - t0))
    env.close()
    return best


def native(env_id: str, **kwargs):
    return lambda num: gym.make_vec(env_id, num_envs=num,
                                    vectorization_mode="vector_entry_point", **kwargs)


def latency(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return (time.perf_counter() - t0) * 1e3


def main() -> None:
    first_make = latency(lambda: gym.make("ikgym/Puma560-v0"))
    later_make = min(latency(lambda: gym.make("ikgym/Puma560-v0")) for _ in range(5))
    make_vec = latency(lambda: native("ikgym/Puma560-v0")(8))
    make_vec_sync = latency(lambda: gym.make_vec("ikgym/Puma560-v0", num_envs=8,
                                                 vectorization_mode="sync"))
    print("latency [ms]: first gym.make('ikgym/Puma560-v0') after import "
          f"{first_make:.0f}, later makes {later_make:.1f}; make_vec of 8 PUMA envs: native "
          f"{make_vec:.1f}, sync {make_vec_sync:.1f}\n")

    acrobot = single_rate("Acrobot-v1", 5000)
    print(f"{'single env (unwrapped, zero action)':44s} {'steps/s':>9s} {'vs Acrobot':>11s}")
    print(f"{'Acrobot-v1':44s} {acrobot:9.0f} {1.0:10.2f}x")
    for env_id in ENV_IDS:
        dynamic = "Dynamics" in env_id
        for inverse in INVERSES:
            for backend in (("analytic", "pymunk") if env_id == "ikgym/Planar3R-Dynamics-v0"
                            else ("",)):
                kwargs = {"inverse": inverse, **({"backend": backend} if backend else {})}
                rate = single_rate(env_id, 150 if dynamic else 2000, **kwargs)
                label = f"{env_id} {inverse} {backend}".strip()
                print(f"{label:44s} {rate:9.0f} {rate / acrobot:10.2f}x")

    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    cases = {
        "CartPoleVectorEnv": CartPoleVectorEnv,
        "ikgym/Planar3R-v0 ej": native("ikgym/Planar3R-v0", inverse="ej"),
        "ikgym/Planar3R-v0 ej cycle": native("ikgym/Planar3R-v0", inverse="ej", task="cycle"),
        "ikgym/Puma560-v0 ej": native("ikgym/Puma560-v0", inverse="ej"),
        "ikgym/Planar3R-Dynamics-v0 ej": native("ikgym/Planar3R-Dynamics-v0", inverse="ej"),
    }
    print(f"\n{'native vector env, steps/s in total':32s}"
          + "".join(f"{'N = ' + str(n):>13s}" for n in SIZES))
    rates = {name: [vector_rate(make, n) for n in SIZES] for name, make in cases.items()}
    for name, row in rates.items():
        print(f"{name:32s}" + "".join(f"{r:13.0f}" for r in row))
    cart = rates["CartPoleVectorEnv"]
    for name, row in rates.items():
        if name != "CartPoleVectorEnv":
            print(f"{name:32s}" + "".join(f"{r / c:12.3f}x" for r, c in zip(row, cart,
                                                                             strict=True)))


if __name__ == "__main__":
    main()
