"""Trained agents as leaderboard methods: discovery, loading, and what an agent observes.

An agent is a folder written by ``ikgym train`` (:mod:`ikgym.benchmarks.rl.train`)::

    <agents_dir>/<robot>-<algo>-<mode>-<task>-s<seed>/
        model.zip    the stable-baselines3 model
        card.json    algorithm, hyperparameters, timesteps, seed, wall time, steps/s, versions,
                     robot, task, residual mode, the Ritz map c* the residual is added to,
                     and the SHA-256 of model.zip

Both files are written atomically, the model first and the card last, so a folder whose card is
missing, unreadable or does not match the model's hash (a crash between the two writes) is
skipped with a warning rather than scored.

:func:`discover` turns every complete folder into an :class:`AgentMethod`, a
:class:`~ikgym.benchmarks.methods.Method` whose ``make_policy(env)`` loads the model (inside the
process that runs the scenario: methods cross process pools as paths, never as models) and whose
``env_kwargs`` carry the settings that define the action: ``residual_mode`` and
``residual_scale``; ``ritz_map`` returns the training c* exactly. The scenarios (task, cycles,
duration, dt) are the bench's own, as for every other method, so an agent is just another row.

What an agent observes (:func:`observation_indices`): the environment's observation without the
episode phase t / T (and, in the dynamic environments, without q'), i.e.
(sin q, cos q, e, y_d'). The phase depends on the episode length, which differs between training
(one cycle) and scoring (K cycles, a 15 s reach, a 10 s hold); without it the policy is a
function of the state alone and means the same thing in every scenario. The kinematic
environments have no q', so an agent trained there sees the same quantities in the hold.

Nothing here imports stable-baselines3 or torch at module level: ``ikgym bench`` works without
the ``rl`` extra, and then skips the agents it finds, saying so.
"""

from __future__ import annotations

import hashlib
import json
import re
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from ...envs import DynamicEnv
from ...fitting import AugmentingMap
from ...robots import MissingExtra, require_extra
from ..methods import Method

CARD, MODEL = "card.json", "model.zip"
SCHEMA = "ikgym.agent/1"
ALGOS = {"ppo": "PPO", "sac": "SAC"}  #: algo key -> stable-baselines3 class name


def require_rl():
    """Import and return stable_baselines3 (and torch), or raise
    :class:`~ikgym.robots.MissingExtra` naming the ``rl`` extra."""
    return require_extra("rl", "stable_baselines3", "torch")


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256(path) -> str:
    return sha256_bytes(Path(path).read_bytes())


# -- what an agent observes ---------------------------------------------------------------------
def observation_indices(env) -> np.ndarray:
    """Entries of ``env``'s observation an agent sees: (sin q, cos q, e, y_d'), no phase, no q'.

    Kinematic envs observe (sin q, cos q, e, y_d', t/T), dynamic ones
    (sin q, cos q, q', e, y_d', t/T); the result indexes either into the same 2n + 2m values.
    """
    inner = env.unwrapped
    n, m = inner.robot.n, inner.robot.m
    if isinstance(inner, DynamicEnv):
        return np.r_[0:2 * n, 3 * n:3 * n + 2 * m]
    return np.arange(2 * n + 2 * m)


class AgentPolicy:
    """A loaded SB3 model behind ZeroPolicy's ``predict`` signature, on any ikgym env."""

    def __init__(self, model, env, label: str = "agent"):
        self.model, self.label = model, label
        self.indices = observation_indices(env)
        expected = model.observation_space.shape
        if expected != (self.indices.size,):
            raise ValueError(f"agent {label!r} observes {expected} values, but this env gives it "
                             f"{self.indices.size}; it was trained on another robot")

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation)[..., self.indices]
        return self.model.predict(obs, state=state, episode_start=episode_start,
                                  deterministic=deterministic)

    def __repr__(self) -> str:
        return f"AgentPolicy({self.label!r})"


@lru_cache(maxsize=32)
def load_model(path: str, algo: str, digest: str):
    """The SB3 model at ``path`` (cached per process; ``digest`` keys the cache to the file)."""
    sb3 = require_rl()
    import torch

    torch.set_num_threads(1)  # tiny MLPs: one thread is fastest, and bench runs 2 workers
    return getattr(sb3, ALGOS[algo]).load(path, device="cpu")


# -- agents as methods --------------------------------------------------------------------------
@dataclass(frozen=True)
class AgentMethod(Method):
    """A trained agent on the leaderboard: picklable (a path and its card), loads in the worker."""

    path: str = ""  #: the model.zip
    algo: str = "ppo"
    seed: int = 0
    group: str = ""  #: the name without the seed: rows of one group are aggregated over seeds
    card: dict = field(default_factory=dict, compare=False, repr=False)

    def make_policy(self, env):
        model = load_model(self.path, self.algo, self.card.get("model_sha256", ""))
        return AgentPolicy(model, env, self.name)

    def ritz_map(self, robot, tol: float) -> AugmentingMap:
        """The c* the agent was trained on (not a re-fit: the residual is relative to it)."""
        return AugmentingMap.from_dict(self.card["ritz_map"])


def agent_name(algo: str, mode: str, task: str, seed: int) -> str:
    return f"{algo}-{mode}-{task}-s{seed}"


def folder_name(robot: str, algo: str, mode: str, task: str, seed: int) -> str:
    return f"{robot}-{agent_name(algo, mode, task, seed)}"


def from_card(card: dict, folder: Path) -> AgentMethod:
    """The method of one agent folder (its card already read and checked)."""
    name = agent_name(card["algo"], card["mode"], card["task"], card["seed"])
    return AgentMethod(
        name=name, inverse="ej", basis="linear", degree=1, mode=card["mode"],
        robot=card["robot"],
        env_kwargs=dict(card["eval_env_kwargs"]),
        path=str(folder / MODEL), algo=card["algo"], seed=card["seed"],
        group=re.sub(r"-s\d+$", "", name), card=card)


def read_card(folder: Path) -> dict:
    """The card of an agent folder, checked against its model; ValueError says what is wrong."""
    card_path, model_path = folder / CARD, folder / MODEL
    try:
        card = json.loads(card_path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"unreadable {CARD} ({err})") from None
    if card.get("schema") != SCHEMA:
        raise ValueError(f"{CARD} is not of schema {SCHEMA!r}")
    if not model_path.is_file():
        raise ValueError(f"no {MODEL}")
    if card.get("model_sha256") != sha256(model_path):
        raise ValueError(f"{MODEL} does not match its card (interrupted retraining?)")
    if card.get("algo") not in ALGOS:
        raise ValueError(f"unknown algo {card.get('algo')!r}")
    return card


def discover(agents_dir, robot: str | None = None, check_rl: bool = True) -> list[AgentMethod]:
    """Every complete agent folder in ``agents_dir`` (sorted by name), optionally for one robot.

    A missing folder means no agents. Incomplete or inconsistent folders are skipped with a
    warning; so is everything if stable-baselines3 is not installed (``check_rl``).
    """
    root = Path(agents_dir)
    if not root.is_dir():
        return []
    found = []
    for folder in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
        if not (folder / CARD).exists() and not (folder / MODEL).exists():
            continue
        try:
            card = read_card(folder)
        except ValueError as err:
            warnings.warn(f"skipping agent folder {folder}: {err}", stacklevel=2)
            continue
        if robot is None or card["robot"] == robot:
            found.append(from_card(card, folder))
    if found and check_rl:
        try:
            require_rl()
        except MissingExtra as err:
            warnings.warn(f"skipping {len(found)} agent(s) in {root}: {err}", stacklevel=2)
            return []
    return found
