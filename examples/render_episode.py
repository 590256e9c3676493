"""Render an episode of ikgym/Planar3R-v0 to an animated GIF and its last frame to a PNG.

``python examples/render_episode.py [STEPS] [OUT]`` (default 60 steps, ``results/episode.gif``
and ``results/episode.png``). Frames come from ``render_mode="rgb_array"``; Pillow (a matplotlib
dependency) writes the GIF.
"""

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
from PIL import Image

import ikgym.envs  # noqa: F401  (registers the ikgym/ ids)

steps = int(sys.argv[1]) if len(sys.argv) > 1 else 60
out = Path(sys.argv[2] if len(sys.argv) > 2 else "results/episode.gif")
out.parent.mkdir(parents=True, exist_ok=True)

env = gym.make("ikgym/Planar3R-v0", inverse="ej", task="cycle", render_mode="rgb_array")
env.reset(seed=0)
frames = [env.render()]
for _ in range(steps):
    _, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape, np.float32))
    frames.append(env.render())
    if terminated or truncated:
        break
env.close()

images = [Image.fromarray(f) for f in frames]
images[0].save(out, save_all=True, append_images=images[1:], duration=50, loop=0)
images[-1].save(out.with_suffix(".png"))
print(f"wrote {out} ({len(frames)} frames of {frames[0].shape[1]} x {frames[0].shape[0]}) "
      f"and {out.with_suffix('.png')}")
