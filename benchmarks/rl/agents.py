"""Trained agents as leaderboard methods: discovery, loading, and what an agent observes.

An agent is a folder written by ``ikgym train`` (:mod:`ikgym.benchmarks.rl.train`), one per
run, numbered as the RL Zoo numbers its runs (a retraining never replaces an agent)::

    <agents_dir>/<robot>-<algo>-<mode>-<task>-s<seed>_<run>/
        policy.safetensors  the policy's weights (tensors only: loading runs no code)
        card.json           algorithm, the policy's spec (class, spaces, net_arch, activation),
                            hyperparameters, timesteps, seed, wall time, steps/s, versions,
                            robot, task, residual mode, the Ritz map c* the residual is added
                            to, and the SHA-256 of policy.safetensors
        model.zip           SB3's model, for resuming training only: ``ikgym bench`` never
                            opens it (it holds cloudpickled objects, i.e. code)

What is trusted and what is not: an agent folder is data. The card is JSON, checked against a
whitelist (:func:`check_card`: known fields and types, ``inverse`` "ej", only the evaluation
settings ``residual_mode`` and ``residual_scale`` within bounds, a policy spec of a known class
with bounded sizes); the policy is rebuilt from the spec (:mod:`ikgym.benchmarks.rl.weights`)
and the weights are loaded from the very bytes whose SHA-256 matched the card, read once in the
worker process that uses them, their safetensors header checked against the rebuilt policy
before the library parses it (:func:`~.weights.load_weights`). The folder's files are its own:
a symbolic link (to data elsewhere) is refused. Nothing in the folder is executed. The hash
proves only that the weights and the card belong together (whoever ships the folder ships
both), not who trained them: a hostile folder can make an agent score badly, never run code. A
folder that fails a check is skipped with its reason listed in the leaderboard
(``meta["skipped_agents"]``).

:func:`discover` turns every complete folder into an :class:`AgentMethod`, a
:class:`~ikgym.benchmarks.methods.Method` whose ``make_policy(env)`` rebuilds the policy (inside
the process that runs the scenario: methods cross process pools as cards, never as models) and
whose ``env_kwargs`` carry the settings that define the action: ``residual_mode`` and
``residual_scale``; ``ritz_map`` returns the training c* exactly. The scenarios (task, cycles,
duration, dt) are the bench's own, as for every other method, so an agent is just another row.
Of several runs of one agent, the latest is scored (the others are listed as superseded).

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
from ...envs.base import RESIDUAL_MODES
from ...fitting import AugmentingMap
from ...fitting.files import parse_json, read_bounded
from ...robots import ROBOTS, MissingExtra, make_robot, require_extra
from ...robots.validation import json_number, printable
from ..methods import Method
from .weights import WEIGHTS, check_spec, rebuild

CARD, MODEL = "card.json", "model.zip"
SCHEMA = "ikgym.agent/2"
ALGOS = {"ppo": "PPO", "sac": "SAC"}  #: algo key -> stable-baselines3 class name
TASKS = ("cycle", "reach")
#: the evaluation settings a card may carry to the bench, each required, with its bounds
EVAL_KWARGS = {"residual_mode": RESIDUAL_MODES, "residual_scale": (1e-6, 10.0)}
MAX_CARD_BYTES = 1 << 24  #: 16 MiB: a card is a few kB
MAX_WEIGHTS_BYTES = 1 << 28  #: 256 MiB


def require_rl():
    """Import and return stable_baselines3 (and torch, safetensors), or raise
    :class:`~ikgym.robots.MissingExtra` naming the ``rl`` extra."""
    return require_extra("rl", "stable_baselines3", "torch", "safetensors")


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256(path) -> str:
    return sha256_bytes(Path(path).read_bytes())


def read_agent_file(folder, name: str, limit: int) -> bytes:
    """The bytes of the file ``name`` of an agent folder (at most ``limit``), read once. An agent
    folder holds its own data: the folder or the file as a symbolic link (to data elsewhere) is
    refused, as is anything but a regular file (:func:`read_bounded`)."""
    folder = Path(folder)
    if folder.is_symlink():
        raise ValueError("the agent folder is a symbolic link; copy the agent folder instead of "
                         "linking it")
    if (folder / name).is_symlink():
        raise ValueError(f"{name} is a symbolic link, not a regular file; copy the file into the "
                         f"agent folder")
    return read_bounded(folder / name, limit, name, follow_symlinks=False)  # nor one made since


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
    """A rebuilt SB3 policy behind ZeroPolicy's ``predict`` signature, on any ikgym env."""

    def __init__(self, policy, env, label: str = "agent"):
        self.policy, self.label = policy, label
        self.indices = observation_indices(env)
        expected = policy.observation_space.shape
        if expected != (self.indices.size,):
            raise ValueError(f"agent {label!r} observes {expected} values, but this env gives it "
                             f"{self.indices.size}; it was trained on another robot")

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation)[..., self.indices]
        return self.policy.predict(obs, state=state, episode_start=episode_start,
                                   deterministic=deterministic)

    def __repr__(self) -> str:
        return f"AgentPolicy({self.label!r})"


@lru_cache(maxsize=32)
def _load_policy(folder: str, digest: str, algo: str, spec_json: str):
    require_rl()
    import torch

    torch.set_num_threads(1)  # tiny MLPs: one thread is fastest, and bench runs 2 workers
    data = read_agent_file(folder, WEIGHTS, MAX_WEIGHTS_BYTES)  # read once: hash these bytes
    if sha256_bytes(data) != digest:
        raise ValueError(f"{WEIGHTS} does not match its card's SHA-256 (changed after "
                         f"training?)")
    return rebuild(json.loads(spec_json), algo, data)


def load_policy(card: dict, folder) -> object:
    """The card's policy with the weights in ``folder``, whose bytes are hashed as loaded
    (cached per process, keyed by the hash)."""
    return _load_policy(str(folder), card["weights_sha256"], card["algo"],
                        json.dumps(card["policy"], sort_keys=True))


# -- agents as methods --------------------------------------------------------------------------
@dataclass(frozen=True)
class AgentMethod(Method):
    """A trained agent on the leaderboard: picklable (a folder and its card), loads in the
    worker."""

    path: str = ""  #: the agent's folder
    algo: str = "ppo"
    seed: int = 0
    group: str = ""  #: the name without the seed: rows of one group are aggregated over seeds
    card: dict = field(default_factory=dict, compare=False, repr=False)

    def make_policy(self, env):
        return AgentPolicy(load_policy(self.card, self.path), env, self.name)

    def ritz_map(self, robot, tol: float) -> AugmentingMap:
        """The c* the agent was trained on (not a re-fit: the residual is relative to it)."""
        return AugmentingMap.from_dict(self.card["ritz_map"])


def agent_name(algo: str, mode: str, task: str, seed: int) -> str:
    return f"{algo}-{mode}-{task}-s{seed}"


def folder_name(robot: str, algo: str, mode: str, task: str, seed: int) -> str:
    """The folder name of an agent without its run number (runs are ``<name>_<k>``)."""
    return f"{robot}-{agent_name(algo, mode, task, seed)}"


RUN = re.compile(r"^(?P<base>.+)_(?P<run>[1-9][0-9]{0,8})$")


def next_run(root: Path, base: str) -> int:
    """1 + the highest run number of ``base`` in ``root`` (RL Zoo style ``<base>_<k>``)."""
    runs = [int(m["run"]) for p in root.iterdir() if (m := RUN.match(p.name)) and
            m["base"] == base] if root.is_dir() else []
    return max(runs, default=0) + 1


def from_card(card: dict, folder: Path) -> AgentMethod:
    """The method of one agent folder (its card already read and checked)."""
    name = agent_name(card["algo"], card["mode"], card["task"], card["seed"])
    return AgentMethod(
        name=name, inverse="ej", basis="linear", degree=1, mode=card["mode"],
        robot=card["robot"],
        env_kwargs=dict(card["eval_env_kwargs"]),
        path=str(folder), algo=card["algo"], seed=card["seed"],
        group=re.sub(r"-s\d+$", "", name), card=card)


def check_choice(card: dict, key: str, choices) -> None:
    """``card[key]`` is one of ``choices`` (ValueError naming the key otherwise)."""
    if not isinstance(card.get(key), str) or card[key] not in choices:
        raise ValueError(f"{key} must be one of {', '.join(choices)}, got "
                         f"{printable(card.get(key), 60)}")


def check_eval_kwargs(kwargs, mode: str) -> dict:
    """The card's evaluation settings: exactly :data:`EVAL_KWARGS`, each within its bounds."""
    if not isinstance(kwargs, dict):
        raise ValueError(f"eval_env_kwargs must be an object, got {type(kwargs).__name__}")
    unknown, missing = set(kwargs) - set(EVAL_KWARGS), set(EVAL_KWARGS) - set(kwargs)
    if unknown or missing:
        raise ValueError(f"eval_env_kwargs must be exactly {', '.join(EVAL_KWARGS)}"
                         + (f"; unknown: {printable(', '.join(sorted(map(str, unknown))), 80)}"
                            if unknown else "")
                         + (f"; missing: {', '.join(sorted(missing))}" if missing else ""))
    if kwargs["residual_mode"] != mode:
        raise ValueError(f"eval_env_kwargs residual_mode {printable(kwargs['residual_mode'], 40)} "
                         f"is not the card's mode {mode!r}")
    lo, hi = EVAL_KWARGS["residual_scale"]
    assert isinstance(lo, float) and isinstance(hi, float)
    if not json_number(kwargs["residual_scale"], lo, hi):
        raise ValueError(f"eval_env_kwargs residual_scale must be a number in [{lo:g}, {hi:g}], "
                         f"got {printable(kwargs['residual_scale'], 40)}")
    return kwargs


def check_card(card) -> dict:
    """``card`` checked as the data it is (see the module docstring); ValueError says what is
    wrong."""
    if not isinstance(card, dict):
        raise ValueError(f"{CARD} must hold a JSON object, got a {type(card).__name__}")
    if card.get("schema") != SCHEMA:
        old = " (model.zip only: a pickle, which ikgym bench never loads; retrain the agent)" \
            if card.get("schema") == "ikgym.agent/1" else ""
        raise ValueError(f"{CARD} is not of schema {SCHEMA!r}{old}")
    check_choice(card, "robot", tuple(ROBOTS))
    check_choice(card, "algo", tuple(ALGOS))
    check_choice(card, "mode", RESIDUAL_MODES)
    check_choice(card, "task", TASKS)
    if card.get("inverse") != "ej":
        raise ValueError(f"inverse must be 'ej' (agents are residuals on the extended "
                         f"Jacobian), got {printable(card.get('inverse'), 40)}")
    seed = card.get("seed")
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**32:
        raise ValueError(f"seed must be an integer in [0, 2^32), got {printable(seed, 40)}")
    check_eval_kwargs(card.get("eval_env_kwargs"), card["mode"])
    digest = card.get("weights_sha256")
    if not isinstance(digest, str) or not re.fullmatch(r"[0-9a-f]{64}", digest):
        raise ValueError("weights_sha256 must be 64 hex digits")
    check_spec(card.get("policy"), card["algo"])
    try:
        ritz = AugmentingMap.from_dict(card.get("ritz_map"))  # type: ignore[arg-type]
    except ValueError as err:
        raise ValueError(f"ritz_map: {err}") from None
    robot = make_robot(card["robot"])
    if ritz.n != robot.n or ritz.s != robot.n - robot.m:
        raise ValueError(f"ritz_map is for n = {ritz.n}, s = {ritz.s}, not for {card['robot']}")
    if card["policy"]["action_space"]["shape"] != [ritz.coefficients.size]:
        raise ValueError(f"policy action_space must have {ritz.coefficients.size} entries "
                         f"(the Ritz coefficients)")
    return card


def read_card(folder: Path) -> dict:
    """The card of an agent folder, checked, and its weights' hash; ValueError says what is
    wrong."""
    card = check_card(parse_json(read_agent_file(folder, CARD, MAX_CARD_BYTES), CARD))
    if not (folder / WEIGHTS).exists() and not (folder / WEIGHTS).is_symlink():
        raise ValueError(f"no {WEIGHTS}")
    weights = read_agent_file(folder, WEIGHTS, MAX_WEIGHTS_BYTES)
    if card["weights_sha256"] != sha256_bytes(weights):
        raise ValueError(f"{WEIGHTS} does not match its card (interrupted retraining?)")
    return card


def scan(agents_dir, robot: str | None = None, check_rl: bool = True):
    """(agents, skipped): every complete agent folder in ``agents_dir`` as a method (the latest
    run of each name, sorted by folder), and {folder: why it was skipped} for the others.

    A missing folder means no agents. Everything is skipped if stable-baselines3 is not
    installed (``check_rl``).
    """
    root = Path(agents_dir)
    if not root.is_dir():
        return [], {}
    found: dict[tuple, tuple] = {}
    skipped: dict[str, str] = {}
    for folder in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
        if not any((folder / f).exists() for f in (CARD, MODEL, WEIGHTS)):
            continue
        try:
            card = read_card(folder)
        except ValueError as err:
            skipped[str(folder)] = str(err)
            continue
        if robot is not None and card["robot"] != robot:
            continue
        method = from_card(card, folder)
        key = (method.robot, method.name)
        match = RUN.match(folder.name)
        run = int(match["run"]) if match else 0
        if key in found:
            older, newer = sorted([found[key], (run, method)], key=lambda x: x[0])
            skipped[older[1].path] = f"superseded by the later run {newer[1].path}"
            found[key] = newer
        else:
            found[key] = (run, method)
    methods = sorted((m for _, m in found.values()), key=lambda m: m.path)
    if methods and check_rl:
        try:
            require_rl()
        except MissingExtra as err:
            skipped.update({m.path: str(err) for m in methods})
            return [], skipped
    return methods, skipped


def discover(agents_dir, robot: str | None = None, check_rl: bool = True) -> list[AgentMethod]:
    """The agents of :func:`scan`, with a warning for each folder skipped."""
    methods, skipped = scan(agents_dir, robot, check_rl)
    for folder, reason in skipped.items():
        warnings.warn(f"skipping agent folder {folder}: {reason}", stacklevel=2)
    return methods
