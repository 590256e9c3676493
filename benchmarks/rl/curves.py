"""Learning curves of the path agents (from their cards) beside the untrained maps' level.

Each agent's card holds its EvalCallback curve: the mean deterministic return on the fixed
validation paths (training distribution, never the test set) against training decisions. The
figure draws, per algorithm, the mean over seeds and the band between the worst and best seed,
and as horizontal lines the validation return of the box Ritz map (zero residual) and of the
Ritz map fitted over the training paths, measured on the same validation paths.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...fitting import AugmentingMap, Linear
from ...robots import make_robot
from ..paths.closed import PathSampler
from .generalize import VALIDATION_PATHS, VALIDATION_SEED, PathList, base_map, decision_env
from .generalize import discover as discover_agents


def validation_return(robot: str, ritz_map: AugmentingMap, count: int = VALIDATION_PATHS) -> float:
    """Mean return of the zero residual around ``ritz_map`` on the validation paths."""
    sampler = PathSampler(make_robot(robot))
    paths = sampler.sample(np.random.default_rng(VALIDATION_SEED), count)
    env = decision_env(robot, ritz_map, PathList(sampler, paths))
    total = 0.0
    for _ in paths:
        env.reset()
        total += env.step(np.zeros(env.action_space.shape, dtype=np.float32))[1]
    return total / len(paths)


def plot(robot: str, agents_dir, path, distribution_c=None) -> Path:
    """Write the learning-curve figure of ``robot``'s agents in ``agents_dir`` to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    agents = discover_agents(agents_dir, robot)
    groups: dict[str, list] = {}
    for a in agents:  # x: env steps (episode mode: a decision is a whole cycle)
        curve = np.array(a.card["learning_curve"], dtype=float)
        curve[:, 0] *= a.card["env_steps"] / a.card["decisions"]
        groups.setdefault(a.group, []).append(curve)
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), dpi=120)
    for name, curves in sorted(groups.items()):
        ax = axes[1 if name.endswith(("-blend", "-step")) else 0]
        steps = min(len(c) for c in curves)
        x = curves[0][:steps, 0]
        y = np.stack([c[:steps, 1] for c in curves])
        line, = ax.plot(x, y.mean(0), label=f"{name} (mean of {len(curves)} seeds)")
        ax.fill_between(x, y.min(0), y.max(0), color=line.get_color(), alpha=0.2)
    ritz = base_map(robot, "linear")
    axes[0].axhline(validation_return(robot, ritz), color="k", ls="--",
                    label="ej-ritz (box fit)")
    if distribution_c is not None:
        fitted = AugmentingMap(Linear(make_robot(robot).n), np.asarray(distribution_c))
        axes[0].axhline(validation_return(robot, fitted), color="gray", ls=":",
                        label="ej-ritz-paths (fit over training paths)")
    axes[0].set_title(f"{robot}: one residual per path (episode mode)", fontsize=9)
    axes[1].set_title(f"{robot}: a decision every step (blend; step: with its "
                      "repeatability term)", fontsize=9)
    for ax in axes:
        ax.set_xlabel("training env steps (dt = 0.1 s; 60 per path)")
        ax.set_xscale("log")
        ax.set_ylabel(f"mean validation return ({VALIDATION_PATHS} paths)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
