"""``ikgym train``: a stable-baselines3 agent that learns a residual on the Ritz coefficients.

The environment is the kinematic one with ``inverse="ej"``: the action a in [-1, 1]^d sets
h(q) = (c* + residual_scale a)^T phi(q) around the Ritz fit c* (linear basis), and the reward is
-(w_error |e|^2 + w_leakage delta) dt per step, minus w_closure |q_end - q_start|^2 at the end of
every closed cycle (``task="cycle"``). The zero action is the Ritz baseline.

Residual modes
--------------
``episode``
    One residual per episode: the first action is held for the whole episode, so the algorithm
    stays a true extended Jacobian, h(q) = c^T phi(q) with c constant, and keeps its
    repeatability (closed task paths give closed joint paths, up to extended singularities).
    The agent chooses c from the episode's first observation. Trained as the one-step decision
    that it is: :class:`EpisodeDecision` makes each episode a single agent step whose reward is
    the episode's return, so no credit is spread over the steps whose actions the env ignores.
``step``
    A state-dependent residual, a new c every step. More freedom (c can follow the leakage
    minimiser along the path), but h is no longer a fixed function of q: repeatability is not
    guaranteed, and the closure penalty is what keeps the drift down.

What the agent observes: (sin q, cos q, e, y_d'), the env's observation without the phase
(see :func:`ikgym.benchmarks.rl.agents.observation_indices` for why).

Training episodes and timesteps
-------------------------------
``timesteps`` counts environment steps (dt = 0.05 s of simulated motion) in both modes, so
budgets and steps/s compare across modes; in episode mode the agent makes one decision per
episode. ``task="cycle"`` trains on one closed cycle A -> B -> C -> A (``cycles=1``, 120 steps)
instead of the env's default 3 (a stationary policy repeats itself every cycle, and the bench
scores K = 10); ``task="reach"`` is the paper's 15 s IK run (300 steps). ``ikgym bench`` scores
the agents on its standard scenarios, with only ``residual_mode`` and ``residual_scale`` (and
c*) carried over from training.

Hyperparameters
---------------
Data, in the RL Zoo layout: ``hyperparams/ppo.yml`` and ``hyperparams/sac.yml`` beside this
module, keyed by env id (``ikgym/Planar3R-v0``, ``ikgym/Puma560-v0``) and then residual mode,
with ``n_timesteps``, ``policy``, ``policy_kwargs`` and the algorithm's keyword arguments
(:func:`hyperparameters` reads them). They were chosen by the short search in
:mod:`ikgym.benchmarks.rl.search`; its results are in ``docs/train_search.md``. Torch runs on
one thread per process, everything on CPU.

Each run is written to a new folder ``<out>/<robot>-<algo>-<mode>-<task>-s<seed>_<run>/`` (run
1, 2, ... as the RL Zoo numbers its runs: retraining never replaces an agent) as
``policy.safetensors`` (the weights), ``card.json`` (the policy's spec beside the rest, and the
weights' SHA-256) and ``model.zip`` (SB3's, for resuming training; never loaded by the bench),
each atomically, the card last (:mod:`ikgym.benchmarks.rl.agents`).

``timesteps`` below one training unit (an episode; for PPO one rollout of ``n_steps``
decisions) is refused; above, it is rounded up to whole units and the card records the steps
actually trained.
"""

from __future__ import annotations

import io
import json
import math
import time
from datetime import datetime, timezone
from importlib import resources
from pathlib import Path

import gymnasium as gym

from ...envs import KinematicEnv, ZeroPolicy
from ...envs.base import RESIDUAL_MODES
from ...fitting import fit
from ...fitting.files import output_folder, write_atomic
from ...robots import ROBOTS, make_robot, positive_int, require_extra
from ...robots.validation import printable
from ..provenance import versions
from ..scenarios import rollout
from .agents import (
    ALGOS,
    CARD,
    MODEL,
    SCHEMA,
    TASKS,
    WEIGHTS,
    folder_name,
    next_run,
    observation_indices,
    require_rl,
    sha256_bytes,
)
from .weights import policy_spec, weights_bytes

#: most env steps one ``ikgym train`` may ask for
MAX_TIMESTEPS = 10**9

#: training-env settings per task (the bench always scores on its standard scenarios)
TRAIN_ENV = {"cycle": {"cycles": 1}, "reach": {}}
#: env settings that define the policy's action, carried to the bench with the agent
RESIDUAL_SCALE = 0.1

#: the env id of each robot's training env: the keys of hyperparams/<algo>.yml
ENV_ID = {"planar3r": "ikgym/Planar3R-v0", "puma560": "ikgym/Puma560-v0"}


def hyperparameters(algo: str, robot: str, mode: str) -> dict:
    """The hyperparameters of ``algo`` for ``robot``'s env and residual ``mode``, read from the
    package's ``hyperparams/<algo>.yml`` (YAML, loaded with ``yaml.safe_load``: data only)."""
    yaml = require_extra("rl", "yaml")
    text = (resources.files(__package__) / "hyperparams" / f"{algo}.yml").read_text()
    return yaml.safe_load(text)[ENV_ID[robot]][mode]


# -- the training environment -------------------------------------------------------------------
class AgentObservation(gym.ObservationWrapper):
    """The env's observation restricted to what an agent sees (no phase, no q')."""

    def __init__(self, env):
        super().__init__(env)
        self.indices = observation_indices(env)
        space = env.observation_space
        self.observation_space = gym.spaces.Box(space.low[self.indices],
                                                space.high[self.indices], dtype=space.dtype)

    def observation(self, observation):
        return observation[self.indices]


class EpisodeDecision(gym.Wrapper):
    """``residual_mode="episode"`` as a one-step decision: one action runs a whole episode.

    ``step(a)`` holds ``a`` until the inner episode ends and returns its return as the reward,
    with ``terminated=True`` (nothing follows the decision) and ``info["env_steps"]``.
    """

    def step(self, action):
        total, steps = 0.0, 0
        while True:
            obs, reward, terminated, truncated, info = self.env.step(action)
            total, steps = total + float(reward), steps + 1
            if terminated or truncated:
                return obs, total, True, False, {**info, "env_steps": steps}


def train_env(robot, mode: str, task: str, ritz_map, env_kwargs=None):
    """The environment an agent trains on (episode mode: wrapped as one-step decisions)."""
    kwargs = {**TRAIN_ENV[task], "residual_scale": RESIDUAL_SCALE, **(env_kwargs or {})}
    env = AgentObservation(KinematicEnv(robot, "ej", task, residual_mode=mode,
                                        ritz_map=ritz_map, **kwargs))
    return EpisodeDecision(env) if mode == "episode" else env


def vector_train_env(robot, mode: str, task: str, ritz_map, env_kwargs, n_envs: int, single):
    """``n_envs`` training envs in one native vector env, as an SB3 VecEnv (step mode)."""
    from ...envs import KinematicVectorEnv
    from ...envs.sb3 import SB3VecEnv

    if mode != "step":
        raise ValueError(f"n_envs > 1 needs mode='step', got mode={mode!r}")
    kwargs = {**TRAIN_ENV[task], "residual_scale": RESIDUAL_SCALE, **(env_kwargs or {})}
    venv = KinematicVectorEnv(n_envs, robot, "ej", task, residual_mode=mode, ritz_map=ritz_map,
                              **kwargs)
    return SB3VecEnv(venv, observation_indices(single))


def episode_steps(env) -> int:
    inner = env.unwrapped
    inner.reset(seed=0)
    return int(round(inner.reference.duration / inner.dt))


def evaluate(env, policy) -> float:
    """Return of one deterministic episode of ``policy`` on a training env (either mode)."""
    return float(rollout(env, policy).reward)


# -- progress -----------------------------------------------------------------------------------
def progress_callback(total: int, label: str, disable: bool, eval_env=None, points: int = 10):
    """A tqdm bar in environment steps, as an SB3 callback (SB3's own bar needs rich, and counts
    agent steps, which in episode mode are whole episodes). With ``eval_env`` it also records the
    learning curve: the deterministic return every ``total / points`` env steps."""
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm.auto import tqdm

    class EnvStepProgress(BaseCallback):
        env_steps = 0

        def _on_training_start(self):
            self.bar = tqdm(total=total, desc=label, unit="step", disable=disable,
                            dynamic_ncols=True)
            self.curve, self.every = [], max(total // points, 1)
            self.next = self.every

        def _on_step(self):
            n = sum(info.get("env_steps", 1) for info in self.locals["infos"])
            self.env_steps += n
            self.bar.update(n)
            if eval_env is not None and self.env_steps >= self.next:
                self.next += self.every
                self.curve.append([self.env_steps, round(evaluate(eval_env, self.model), 4)])
            return True

        def _on_training_end(self):
            self.bar.close()

    return EnvStepProgress()


# -- training -----------------------------------------------------------------------------------
def _check(robot, algo, mode, task, timesteps, seed):
    for label, value, choices in (("robot", robot, tuple(ROBOTS)), ("algo", algo, tuple(ALGOS)),
                                  ("mode", mode, RESIDUAL_MODES), ("task", task, TASKS)):
        if value not in choices:
            raise ValueError(f"unknown {label} {value!r}; choose one of {', '.join(choices)}")
    if timesteps is not None:
        positive_int(timesteps, "timesteps", maximum=MAX_TIMESTEPS)
    positive_int(seed, "seed", minimum=0, maximum=2**32 - 1)


#: run numbers are 1 .. MAX_RUN (the RL Zoo's ``<base>_<k>``; agents.RUN reads 9 digits)
MAX_RUN = 999_999_999


def new_run_folder(out: Path, base: str) -> Path:
    """A new, empty ``<out>/<base>_<k>`` (k one above the highest run there; mkdir is atomic,
    so two trainings at once get two numbers). ValueError once k would pass :data:`MAX_RUN`
    or after 100 lost races (it looped forever past 9 digits)."""
    for _ in range(100):
        k = next_run(out, base)
        if k > MAX_RUN:
            raise ValueError(f"{printable(str(out))} already holds run {MAX_RUN} of "
                             f"{printable(base)}; pass another --out")
        folder = out / f"{base}_{k}"
        try:
            folder.mkdir()
            return folder
        except FileExistsError:
            continue
    raise OSError(f"no free run folder for {printable(base)} in {printable(str(out))} after "
                  f"100 tries (another process keeps taking them); pass another --out")


def train(robot: str = "planar3r", algo: str = "ppo", mode: str = "episode",
          task: str = "cycle", timesteps: int | None = None, seed: int = 0,
          out="results/agents", hyperparams: dict | None = None, env_kwargs: dict | None = None,
          progress: bool = True, n_envs: int = 1) -> tuple[dict, Path]:
    """Train one agent and write it to ``out``; returns (card, folder).

    ``hyperparams`` override entries of :func:`hyperparameters` (``policy_kwargs`` merged);
    ``env_kwargs`` override the training env (e.g. shorter episodes in the tests;
    ``residual_scale`` is carried to the bench with the agent). ``n_envs`` > 1 (step mode)
    trains on the native vector env through :func:`ikgym.envs.sb3.SB3VecEnv`. Raises
    :class:`~ikgym.robots.MissingExtra` without stable-baselines3.
    """
    sb3 = require_rl()
    import torch

    _check(robot, algo, mode, task, timesteps, seed)
    hp = hyperparameters(algo, robot, mode)
    for key, value in (hyperparams or {}).items():
        if key == "policy_kwargs":
            hp["policy_kwargs"] = {**hp.get("policy_kwargs", {}), **value}
        else:
            hp[key] = value
    timesteps = int(timesteps or hp["n_timesteps"])
    hp["n_timesteps"] = timesteps
    out = output_folder(Path(out))
    ritz = fit(make_robot(robot), "linear", tol=1e-4).map
    env = train_env(robot, mode, task, ritz, env_kwargs)
    length = episode_steps(env)
    if positive_int(n_envs, "n_envs") > 1:
        env = vector_train_env(robot, mode, task, ritz, env_kwargs, n_envs, env)
    decisions = math.ceil(timesteps / length) if mode == "episode" else timesteps

    torch.set_num_threads(1)
    kwargs = {k: v for k, v in hp.items() if k not in ("n_timesteps", "policy")}
    model = getattr(sb3, ALGOS[algo])(hp["policy"], env, seed=seed, device="cpu", verbose=0,
                                       **kwargs)
    unit = length if mode == "episode" else 1  # env steps per decision
    if algo == "ppo":  # PPO collects whole rollouts of n_steps decisions
        unit *= model.n_steps
    if timesteps < unit:
        what = f"one PPO rollout of {model.n_steps} decisions" if algo == "ppo" else \
            "one decision"
        raise ValueError(f"timesteps {timesteps} is below the minimum of {unit} for {algo} "
                         f"{mode} mode on task {task} ({what}"
                         f"{f' of {length} env steps' if mode == 'episode' else ''}); "
                         f"pass --timesteps {unit} or more")
    if algo == "ppo":
        decisions = math.ceil(decisions / model.n_steps) * model.n_steps
    eval_env = train_env(robot, mode, task, ritz, env_kwargs)
    bar = progress_callback(decisions * (length if mode == "episode" else 1),
                            f"{robot} {algo}-{mode}-{task} s{seed}", not progress, eval_env)
    t0 = time.perf_counter()
    model.learn(decisions, callback=bar)
    wall = time.perf_counter() - t0

    score = evaluate(eval_env, model)
    baseline = evaluate(eval_env, ZeroPolicy(eval_env.action_space, "ej-ritz"))
    buf = io.BytesIO()
    model.save(buf)
    data, weights = buf.getvalue(), weights_bytes(model.policy)
    folder = new_run_folder(out, folder_name(robot, algo, mode, task, seed))
    scale = {**TRAIN_ENV[task], "residual_scale": RESIDUAL_SCALE, **(env_kwargs or {})}
    card = {
        "schema": SCHEMA,
        "name": folder.name,
        "run": int(folder.name.rsplit("_", 1)[1]),
        "robot": robot, "inverse": "ej", "algo": algo, "mode": mode, "task": task,
        "seed": int(seed),
        "timesteps": int(bar.env_steps),
        "agent_steps": int(model.num_timesteps),
        "episodes": int(bar.env_steps // length) if length else None,
        "episode_steps": length,
        "wall_time_s": round(wall, 3),
        "steps_per_second": round(bar.env_steps / wall, 1),
        "hyperparameters": hp,
        "train_env_kwargs": {"task": task, "residual_mode": mode, **scale},
        "eval_env_kwargs": {"residual_mode": mode, "residual_scale": scale["residual_scale"]},
        "observation": "sin q, cos q, e = k(q) - y_d, y_d' (the env's phase t/T and q' dropped)",
        "final_return": score,
        "ritz_return": baseline,
        "learning_curve": bar.curve,  #: [env steps, deterministic return] (incl. eval time)
        "ritz_map": ritz.to_dict(),
        "versions": versions(),
        "torch_threads": torch.get_num_threads(),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "policy": policy_spec(model, algo),
        "weights_file": WEIGHTS,
        "weights_sha256": sha256_bytes(weights),
        "model_file": MODEL,  #: for resuming training only; ikgym bench never loads it
        "model_sha256": sha256_bytes(data),
    }
    write_atomic(folder / MODEL, data)
    write_atomic(folder / WEIGHTS, weights)
    write_atomic(folder / CARD, json.dumps(card, indent=2) + "\n")
    return card, folder
