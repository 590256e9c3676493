"""Render every registered ``ikgym/`` environment to a PNG for its documentation page.

``python docs/render_envs.py [--out docs/_static/envs] [--steps 40]``: each env is reset with
seed 0, stepped ``--steps`` times with the zero action (the plain inverse) and drawn with
``render_mode="rgb_array"``; ids whose extra is missing (the Panda's: robots) are skipped with a
line naming it. The images are tracked in git; rerun this after a change to the drawings.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import ikgym.envs  # noqa: F401  (registers the ids)
from ikgym.robots import MissingExtra

#: most steps a render may take (a few seconds each at worst on the Panda's dynamics)
MAX_STEPS = 1000


def slug(env_id: str) -> str:
    """``ikgym/Planar3R-v0`` -> ``Planar3R-v0`` (the page and image name)."""
    return env_id.split("/", 1)[1]


def env_ids() -> list[str]:
    """Every registered ``ikgym/`` id, in registration order."""
    return [i for i in gym.registry if i.startswith("ikgym/")]


def render(env_id: str, steps: int) -> np.ndarray:
    """The rgb_array frame after ``steps`` zero-action steps from ``reset(seed=0)``."""
    env = gym.make(env_id, render_mode="rgb_array")
    try:
        env.reset(seed=0)
        zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(zero)
            if terminated or truncated:
                break
        return env.render()
    finally:
        env.close()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(Path(__file__).parent / "_static" / "envs"),
                   help="folder of the PNGs (default docs/_static/envs)")
    p.add_argument("--steps", type=int, default=40,
                   help=f"zero-action steps before the frame (default 40, at most {MAX_STEPS})")
    args = p.parse_args(argv)
    if not 0 <= args.steps <= MAX_STEPS:
        p.error(f"--steps must be in [0, {MAX_STEPS}], got {args.steps}")
    import matplotlib.pyplot as plt

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for env_id in env_ids():
        try:
            frame = render(env_id, args.steps)
        except MissingExtra as err:
            print(f"skipped {env_id}: {err}")
            continue
        path = out / f"{slug(env_id)}.png"
        plt.imsave(path, frame)
        print(f"wrote {path} ({frame.shape[1]} x {frame.shape[0]})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
