"""Step many arms at once in ikgym's native vector environment.

``python examples/vector_env.py [NUM_ENVS]`` (default 1024). Row i behaves as the single env
seeded 0 + i; the whole batch is one compiled call per step.
"""

import sys
import time

import gymnasium as gym
import numpy as np

import ikgym.envs  # noqa: F401  (registers the ikgym/ ids)

num_envs = int(sys.argv[1]) if len(sys.argv) > 1 else 1024
envs = gym.make_vec("ikgym/Planar3R-v0", num_envs=num_envs,
                    vectorization_mode="vector_entry_point", inverse="ej", task="cycle")
obs, infos = envs.reset(seed=0)
actions = np.zeros(envs.action_space.shape, dtype=np.float32)  # the plain Ritz map
envs.step(actions)  # on numpy until the kernel is compiled (in the background, once)
steps = 100
start = time.perf_counter()
for _ in range(steps):
    obs, rewards, terminated, truncated, infos = envs.step(actions)
seconds = time.perf_counter() - start
print(f"{num_envs} envs x {steps} steps in {seconds:.2f} s "
      f"({num_envs * steps / seconds:.0f} env steps/s); observations {obs.shape}")
print(f"leakage delta of the Ritz map's extended Jacobian: mean {np.mean(infos['leakage']):.3f}")
envs.close()
