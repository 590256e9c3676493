"""Render every registered ``ikgym/`` environment for its documentation page: a PNG and an
animated GIF, both from the env's own ``render()``.

``python docs/render_envs.py [--out docs/_static/envs] [--steps 40] [--frames 36]``: each env
is reset with seed 0 and stepped with the zero action (the plain inverse), drawn with
``render_mode="rgb_array"``: the PNG after ``--steps`` steps, the GIF over one episode (at most
``--frames`` frames, at most MAX_GIF_STEPS steps, half size, 8 frames a second); ids whose
extra is missing (the Panda's: robots) are skipped with a line naming it. The images are
tracked in git; rerun this after a change to the drawings.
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
#: most steps a GIF spans, and most frames it holds
MAX_GIF_STEPS, MAX_FRAMES = 400, 100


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


def episode_frames(env_id: str, frames: int) -> list[np.ndarray]:
    """About ``frames`` rgb_array frames spread over one zero-action episode from
    ``reset(seed=0)`` (at most MAX_GIF_STEPS steps)."""
    env = gym.make(env_id, render_mode="rgb_array")
    try:
        env.reset(seed=0)
        core = env.unwrapped.core
        steps = min(MAX_GIF_STEPS, max(1, int(round(core.reference_duration / core.dt))))
        every = max(1, steps // frames)
        zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
        shots = [env.render()]
        for k in range(1, steps + 1):
            _, _, terminated, truncated, _ = env.step(zero)
            if k % every == 0 or terminated or truncated:
                shots.append(env.render())
            if terminated or truncated:
                break
        return shots
    finally:
        env.close()


def save_gif(path: Path, shots: list[np.ndarray]) -> None:
    """The frames as a looping GIF at half size, 8 frames a second (Pillow, matplotlib's)."""
    from PIL import Image

    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in shots]
    images = [im.resize((im.width // 2, im.height // 2), Image.LANCZOS) for im in images]
    images[0].save(path, save_all=True, append_images=images[1:], duration=125, loop=0,
                   optimize=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(Path(__file__).parent / "_static" / "envs"),
                   help="folder of the PNGs (default docs/_static/envs)")
    p.add_argument("--steps", type=int, default=40,
                   help=f"zero-action steps before the frame (default 40, at most {MAX_STEPS})")
    p.add_argument("--frames", type=int, default=36,
                   help=f"frames of the GIF (default 36, at most {MAX_FRAMES}; 0: no GIF)")
    args = p.parse_args(argv)
    if not 0 <= args.steps <= MAX_STEPS:
        p.error(f"--steps must be in [0, {MAX_STEPS}], got {args.steps}")
    if not 0 <= args.frames <= MAX_FRAMES:
        p.error(f"--frames must be in [0, {MAX_FRAMES}], got {args.frames}")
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
        if args.frames:
            shots = episode_frames(env_id, args.frames)
            save_gif(out / f"{slug(env_id)}.gif", shots)
            print(f"wrote {out / slug(env_id)}.gif ({len(shots)} frames)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
