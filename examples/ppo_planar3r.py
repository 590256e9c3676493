"""Train stable-baselines3's PPO on an ikgym environment, then compare it with the Ritz map.

Needs the rl extra. ``python examples/ppo_planar3r.py [TIMESTEPS]`` (default 20000: 56 s on 2
cores at load 2, with a progress bar; 2000 steps take 11 s; the tests pass a short budget). The
action is a residual on the Ritz coefficients, one per episode (``residual_mode="episode"``),
so the trained inverse stays a repeatable extended Jacobian.
"""

import sys

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from tqdm.auto import tqdm

import ikgym.envs  # noqa: F401  (registers the ikgym/ ids)


def episode_return(env, policy) -> float:
    obs, _ = env.reset(seed=0)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        total, done = total + float(reward), terminated or truncated
    return total


class Progress(BaseCallback):
    """A tqdm bar over the training steps (SB3's own needs rich, which the rl extra lacks)."""

    def _on_training_start(self):
        self.bar = tqdm(total=self.locals["total_timesteps"], desc="PPO", unit="step")

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self):
        self.bar.close()


timesteps = int(sys.argv[1]) if len(sys.argv) > 1 else 20_000
env = gym.make("ikgym/Planar3R-v0", inverse="ej", task="cycle", cycles=1,
               residual_mode="episode")
model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, learning_rate=1e-3, seed=0, verbose=0)
model.learn(total_timesteps=timesteps, callback=Progress())

ppo = episode_return(env, lambda obs: model.predict(obs, deterministic=True)[0])
ritz = episode_return(env, lambda obs: np.zeros(env.action_space.shape, np.float32))
print(f"PPO after {timesteps} steps: return {ppo:.3f} (the Ritz map, zero residual: {ritz:.3f})")
