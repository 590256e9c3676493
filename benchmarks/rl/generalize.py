"""Agents that must generalize: an episode-mode residual chosen from the observed closed path.

Each training episode draws a new closed path from the training distribution
(:class:`~.path_env.PathCycleEnv`); the agent sees the start state and the path's features and
chooses one residual a in [-1, 1]^d on the Ritz coefficients of ``basis``, held for the whole
episode (``residual_mode="episode"``; trained at dt = :data:`TRAIN_DT`), so
h(q) = (c* + residual_scale a)^T phi(q) stays a true extended Jacobian and keeps its
repeatability on every path. Trained, as in
:mod:`~.train`, as the one-step decision it is (:class:`~.train.EpisodeDecision`): a
contextual bandit from path to residual. Learning curves come from SB3's ``EvalCallback`` on a
fixed validation set of training-distribution paths (never the held-out test set).

An agent is written to ``<out>/<robot>-<algo>-<basis>-s<seed>/`` as ``policy.safetensors``
(the policy's tensors only: loading runs no pickle) and ``card.json`` (schema
:data:`SCHEMA`: algorithm, hyperparameters, policy_kwargs, timesteps, seed, wall time, steps/s,
the Ritz map, residual_scale, the learning curve and the weights' SHA-256), the card last.

``basis="blend"`` trains the other kind of agent the issue asks for: the inverse itself as the
choice, alpha J^E# + (1 - alpha) J^DC# every step (:mod:`~.blend`), from the state and the path.
"""

from __future__ import annotations

import json
import re
import time
import warnings
from dataclasses import dataclass
from datetime import datetime, timezone
from functools import lru_cache
from pathlib import Path

import gymnasium as gym
import numpy as np

from ...envs.config import MAX_NUM_ENVS
from ...fitting import AugmentingMap, fit
from ...fitting.files import output_folder, write_atomic
from ...robots import make_robot, positive_int, require_extra
from ...robots.validation import json_number, printable
from ..paths.chart import RESIDUAL_BOX, ChartAction, ResidualChart
from ..paths.closed import VALIDATION_PATHS as VALIDATION_PATHS  # the learning curves'
from ..paths.closed import VALIDATION_SEED as VALIDATION_SEED
from ..paths.closed import PathSampler
from ..paths.path_env import PERIOD, make_path_env
from ..protocol.endpoints import CYCLES
from . import PATH_ROBOTS, REWARDS
from .agents import (
    ALGOS,
    CARD,
    RUN,
    WEIGHTS,
    check_choice,
    read_agent_file,
    require_rl,
    sha256_bytes,
)
from .blend import RepeatabilityTerm, blend_kwargs
from .train import EpisodeDecision, hyperparameters, new_run_folder, versions
from .weights import BUILD_ERRORS, build_error, load_weights

SCHEMA = "ikgym.path-agent/1"
#: what the agent chooses: a residual on the linear or polynomial(2) Ritz coefficients (once per
#: path), the blend of the extended Jacobian and the DC inverse (every step), or a residual on
#: the linear coefficients every step with an explicit repeatability term (``step``)
BASES = ("linear", "polynomial", "blend", "step")
#: weight of the explicit repeatability term of the ``step`` agents (:class:`RepeatabilityTerm`)
W_LEVEL_SET = 10.0
#: the residual box of the path study: wider than ikgym train's 0.1, whose box corner binds
RESIDUAL_SCALE = 0.3
#: training step (s): the one-cycle return at 0.1 s agrees with 0.05 s (the bench's) to 4-5
#: digits wherever the run stays regular, at half the cost; agents are scored at 0.05 s
TRAIN_DT = 0.1
RETURN_FLOOR = -100.0

#: the tolerance of the box Ritz fits the residuals are added to (the full bench's)
FIT_TOL = 1e-4
#: the mode key of the path agents in ``hyperparams/<algo>.yml``, under the robot's env id
MODE_KEY = "paths-{basis}"
#: the leakage term of the reward is weighted per robot so that the Ritz map (zero residual)
#: costs this much per cycle on the validation paths: rewards of one scale on every robot (the
#: PUMA leaks ~1000x less than the 3R, which left SAC's entropy term in charge there)
LEAKAGE_RETURN = 5.0


class Timed(gym.Wrapper):
    """Accumulates the wall time spent in ``reset`` and ``step`` (the evaluations' cost)."""

    seconds = 0.0

    def reset(self, **kwargs):
        t0 = time.perf_counter()
        out = self.env.reset(**kwargs)
        self.seconds += time.perf_counter() - t0
        return out

    def step(self, action):
        t0 = time.perf_counter()
        out = self.env.step(action)
        self.seconds += time.perf_counter() - t0
        return out


class PathList:
    """A fixed list of paths handed out in turn (a sampler for validation envs)."""

    def __init__(self, sampler: PathSampler, paths):
        self.robot, self.ritz_map, self.region = sampler.robot, sampler.ritz_map, sampler.region
        self.paths, self.i = list(paths), 0

    def clear(self) -> None:
        self.i = 0

    def sample(self, rng, count: int = 1, batch: int = 16):
        out = [self.paths[(self.i + k) % len(self.paths)] for k in range(count)]
        self.i += count
        return out


def base_map(robot, basis: str) -> AugmentingMap:
    """The box Ritz fit the residual is added to (linear for the blend and step agents)."""
    basis = "linear" if basis in ("blend", "step") else basis
    return fit(make_robot(robot), basis, degree=2 if basis == "polynomial" else 1,
               tol=FIT_TOL).map


def decision_env(robot, ritz_map, sampler=None, residual_scale=RESIDUAL_SCALE, dt=TRAIN_DT,
                 blend: bool = False, step: bool = False, w_leakage: float | None = None,
                 kappa: float | None = None):
    """One closed cycle per decision, on paths from ``sampler`` (default: the distribution);
    the return is clipped at -100, the env's penalty for a singularity (near one, the tracking
    and closure terms of a run that did not stop can reach -1e7 and swamp the critic).
    ``w_leakage``: the reward's leakage weight (default :func:`leakage_weight` of ``robot``).

    ``blend``: instead, one cycle per episode with a decision every step, the blend
    alpha J^E# + (1 - alpha) J^DC# (``inverse="blend"``, :data:`~.blend.BLEND`), rewards
    clipped alike;
    ``step``: a residual every step, with :class:`~.blend.RepeatabilityTerm`;
    ``kappa``: episode mode in the well-posed chart (:class:`~.chart.ChartAction`, the box
    kappa |c*|_F; ``residual_scale`` is then the chart's)."""
    common = {"ritz_map": ritz_map, "cycles": 1, "sampler": sampler, "dt": dt,
              "w_leakage": leakage_weight(robot) if w_leakage is None else w_leakage}
    env: gym.Env
    if blend:
        env = make_path_env(robot, **common, **blend_kwargs())
    else:
        mode = "step" if step else "episode"
        chart = None if kappa is None or step else ResidualChart(ritz_map, kappa)
        scale = residual_scale if chart is None else chart.env_scale()
        env = make_path_env(robot, "ej", residual_mode=mode, residual_scale=scale, **common)
        if chart is not None:
            env = ChartAction(env, chart)
        env = RepeatabilityTerm(env, W_LEVEL_SET) if step else EpisodeDecision(env)
    return gym.wrappers.TransformReward(  # max(r, RETURN_FLOOR), for any SupportsFloat r
        env, lambda r: RETURN_FLOOR if RETURN_FLOOR > float(r) else r)


def decision_envs(robot, ritz_map, sampler, n_envs: int, dt=TRAIN_DT,
                  w_leakage: float | None = None, kappa: float | None = None,
                  reward: str = "return"):
    """``n_envs`` episode-mode decisions in the chart per step, as one SB3 VecEnv
    (:class:`~.decisions.DecisionVecEnv`): rewards, observations and spaces of
    :func:`decision_env` with the same arguments, the rows' cycles run as batches;
    ``reward="metric"``: the held-out test's score of each decision instead."""
    from .decisions import DecisionVecEnv

    kappa = RESIDUAL_BOX[robot] if kappa is None else kappa
    w = leakage_weight(robot) if w_leakage is None else w_leakage
    sampler = sampler or PathSampler(make_robot(robot))
    single = decision_env(robot, ritz_map, sampler, dt=dt, w_leakage=w, kappa=kappa)
    return DecisionVecEnv(n_envs, single, robot, ritz_map, sampler, kappa, dt, w, RETURN_FLOOR,
                          reward=reward)


@lru_cache(maxsize=8)
def leakage_weight(robot: str) -> float:
    """w_leakage such that the linear Ritz map's leakage over one cycle of the median validation
    path costs :data:`LEAKAGE_RETURN` (delta is in different units on every robot; on the
    model-filtered paths a few runs near an extended singularity would set the mean)."""
    from ..paths.planner import ConstantPolicy
    from ..scenarios import rollout

    ritz = base_map(robot, "linear")
    sampler = PathSampler(make_robot(robot), ritz)
    paths = sampler.sample(np.random.default_rng(VALIDATION_SEED), VALIDATION_PATHS)
    leak = []
    for p in paths:
        env = make_path_env(robot, "ej", ritz_map=ritz, path=p, cycles=1, dt=TRAIN_DT)
        trace = rollout(env, ConstantPolicy(np.zeros(env.action_space.shape)))
        leak.append(float(np.mean(trace.leakage[1:])) * env.cycle_env.period)
    return LEAKAGE_RETURN / float(np.median(leak))  # median: the few blow-ups don't set it


def path_hyperparameters(algo: str, robot: str, basis: str, overrides: dict | None = None):
    """The settings of a path agent: ``hyperparams/<algo>.yml`` under the robot's env id and
    the mode ``paths-<basis>`` (RL Zoo layout), then ``overrides`` (a search's trial)."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; choose one of {', '.join(ALGOS)}")
    hp = hyperparameters(algo, robot, MODE_KEY.format(basis=basis))
    for key, value in (overrides or {}).items():
        hp[key] = {**hp[key], **value} if key == "policy_kwargs" else value
    return hp


def build(algo: str, env, hp: dict, seed: int):
    sb3 = require_rl()
    kwargs = {k: v for k, v in hp.items() if k not in ("n_timesteps", "policy")}
    return getattr(sb3, ALGOS[algo])(hp.get("policy", "MlpPolicy"), env, seed=seed,
                                     device="cpu", verbose=0, **kwargs)


def train_path_agent(robot: str = "planar3r", algo: str = "ppo", seed: int = 0,
                     basis: str = "linear", decisions: int | None = None, out="results/paths",
                     hyperparams: dict | None = None, evals: int = 8,
                     report=None, save: bool = True,
                     validation: int = VALIDATION_PATHS,
                     n_envs: int | None = None, plant: str | None = None,
                     reward: str = "return") -> tuple[dict, Path]:
    """Train one path-conditioned agent; returns (card, folder). ``report(decisions,
    mean_validation_return)`` is called after each of the ``evals`` evaluations (the Optuna
    pruner's hook; returning False stops training); ``save=False`` writes nothing.
    ``n_envs`` (default: the hyperparameters' ``n_envs``, else 1) > 1 runs that many decisions
    per step as one batch (:func:`decision_envs`; linear and polynomial only); PPO's
    ``n_steps`` then stays the decisions per update, split over the rows. ``plant``
    (``<robot>-mismatch``): the envs run that robot while the residual, its box and the reward's
    leakage weight stay the model's (learning on the real system); the card records it.
    ``reward="metric"`` (linear and polynomial): every decision, in training and on the
    validation paths, earns the held-out test's score at its step
    (:mod:`~.decisions`), not the cycle return at :data:`TRAIN_DT`."""
    require_rl()
    st = require_extra("rl", "safetensors.torch")
    import torch
    from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import VecMonitor

    from .decisions import TEST_DT, DecisionVecEnv

    class Curve(BaseCallback):  # after each evaluation: [decisions, mean validation return]
        def __init__(self):
            super().__init__()
            self.points = []

        def _on_step(self):
            point = [int(self.num_timesteps), float(evaluation.last_mean_reward)]
            self.points.append(point)
            return True if report is None else report(*point) is not False

    torch.set_num_threads(1)
    if basis not in BASES:
        raise ValueError(f"unknown basis {basis!r}; choose one of {', '.join(BASES)}")
    if reward not in REWARDS:
        raise ValueError(f"unknown reward {reward!r}; choose one of {', '.join(REWARDS)}")
    metric = reward == "metric"
    if robot not in PATH_ROBOTS:
        raise ValueError(f"path agents train on {', '.join(PATH_ROBOTS)}, not {robot!r}")
    if plant is not None and plant != f"{robot}-mismatch":
        raise ValueError(f"a {robot} agent trains on its own model or on {robot}-mismatch, not "
                         f"{plant!r}")
    seed = positive_int(seed, "seed", minimum=0, maximum=2**32 - 1)
    if decisions is not None:  # checked before anything runs or is written (-5 was saved)
        decisions = positive_int(decisions, "decisions", maximum=10**8)
    blend, step = basis == "blend", basis == "step"
    hp = path_hyperparameters(algo, robot, basis, hyperparams)
    decisions = int(decisions or hp["n_timesteps"])
    hp["n_timesteps"] = decisions
    rows = positive_int(hp.pop("n_envs", 1) if n_envs is None else n_envs, "n_envs",
                        maximum=MAX_NUM_ENVS)
    run_hp = dict(hp)
    if rows > 1 or metric:
        if blend or step:
            raise ValueError(f"n_envs > 1 and reward 'metric' batch one-decision episodes; "
                             f"basis {basis!r} decides every step: use n_envs 1, reward "
                             f"'return'")
        if "n_steps" in hp and hp["n_steps"] % rows:
            raise ValueError(f"n_envs must divide n_steps ({hp['n_steps']}), got {rows}")
        if "n_steps" in hp:
            run_hp["n_steps"] = hp["n_steps"] // rows
    base = f"{robot}-{algo}-{basis}-s{seed}"
    if save:
        output_folder(out)  # proven writable before the training
    ritz = base_map(robot, basis)
    sampler = PathSampler(make_robot(robot), ritz)
    kappa = None if blend or step else RESIDUAL_BOX[robot]
    w, runs = leakage_weight(robot), plant or robot  # the model's weight; the plant's envs
    env = (decision_envs(runs, ritz, sampler, rows, kappa=kappa, w_leakage=w, reward=reward)
           if rows > 1 or metric else
           decision_env(runs, ritz, sampler, blend=blend, step=step, kappa=kappa, w_leakage=w))
    val_paths = sampler.sample(np.random.default_rng(VALIDATION_SEED), validation)
    sampler.clear()
    timed: Timed | DecisionVecEnv
    eval_env: Monitor | VecMonitor
    if metric:  # every validation path a row: one step scores them all
        rows_env = decision_envs(runs, ritz, PathList(sampler, val_paths), len(val_paths),
                                 kappa=kappa, w_leakage=w, reward=reward)
        timed, eval_env = rows_env, VecMonitor(rows_env)
    else:
        single = Timed(decision_env(runs, ritz, PathList(sampler, val_paths), blend=blend,
                                    step=step, kappa=kappa, w_leakage=w))
        timed, eval_env = single, Monitor(single)
    model = build(algo, env, run_hp, seed)
    every = max(decisions // evals // rows, 1)  # EvalCallback counts steps of all rows
    curve = Curve()
    evaluation = EvalCallback(eval_env, n_eval_episodes=len(val_paths), eval_freq=every,
                              deterministic=True, verbose=0, callback_after_eval=curve)
    t0 = time.perf_counter()
    with warnings.catch_warnings():  # the rows' VecEnv against the validation DummyVecEnv
        warnings.filterwarnings("ignore", "Training and eval env are not of the same type")
        model.learn(decisions, callback=evaluation)
    wall = time.perf_counter() - t0
    dt = TEST_DT if metric else TRAIN_DT
    per = 1 if blend or step else int(round(PERIOD / dt))  # episode mode: a cycle each
    per *= CYCLES if metric else 1
    steps = int(model.num_timesteps) * per
    tensors = {k: v.detach().contiguous() for k, v in model.policy.state_dict().items()}
    data = st.save(tensors)
    card = {
        "schema": SCHEMA, "name": base, "robot": robot, "algo": algo, "seed": int(seed),
        "basis": basis, "decisions": int(model.num_timesteps), "env_steps": steps,
        "wall_time_s": round(wall, 3), "eval_seconds": round(timed.seconds, 3),
        "steps_per_second": round(steps / max(wall - timed.seconds, 1e-9), 1),  # training only
        "hyperparameters": hp, "n_envs": rows, "train_dt": dt, "reward": reward,
        "kappa": kappa,
        "residual_scale": RESIDUAL_SCALE if kappa is None else
        ResidualChart(ritz, kappa).env_scale(),
        "w_leakage": w, **({"plant": plant} if plant else {}),
        "observation": "sin q, cos q, e, y_d', 6 points along the path",
        "learning_curve": curve.points,  #: [decisions, mean validation return] (EvalCallback)
        "validation": {"seed": VALIDATION_SEED, "paths": len(val_paths)},
        "ritz_map": ritz.to_dict(), "versions": versions(),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "weights_file": WEIGHTS, "weights_sha256": sha256_bytes(data),
    }
    if not save:
        return card, Path(out) / base
    folder = new_run_folder(Path(out), base)  # <base>_<k>: a second run never replaces a first
    card["name"] = folder.name
    write_atomic(folder / WEIGHTS, data)
    write_atomic(folder / CARD, json.dumps(card, indent=2) + "\n")
    return card, folder


# -- loading -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class PathAgent:
    """A trained path agent on the held-out benchmark: picklable, loads in the worker."""

    name: str  #: <algo>-<basis>-s<seed>
    group: str  #: <algo>-<basis>
    folder: str
    card_text: str

    @property
    def card(self) -> dict:
        return json.loads(self.card_text)


#: the bounds of a path agent's card (a card is data: every field is checked before use)
MAX_CARD_BYTES, MAX_WEIGHTS_BYTES = 1 << 22, 1 << 26
MAX_LAYERS, MAX_WIDTH = 4, 1024
RESIDUAL_SCALE_BOUNDS = (1e-6, 10.0)
KAPPA_BOUNDS = (1e-3, 100.0)


#: the leakage weight of a card that does not record one (written before it was tuned per robot)
W_LEAKAGE = 0.1


def policy_kwargs(card: dict) -> dict:
    """The card's ``hyperparameters.policy_kwargs`` ({} if it has none: SB3's defaults), as the
    card check and the loader both read it."""
    return card["hyperparameters"].get("policy_kwargs", {})


def check_policy_kwargs(kw) -> dict:
    """The only policy_kwargs a path agent may carry: net_arch (at most MAX_LAYERS layers of at
    most MAX_WIDTH units, or SB3's dict of pi/vf/qf lists), log_std_init and use_sde (a bool;
    SAC's cards record it)."""
    if not isinstance(kw, dict):
        raise ValueError("hyperparameters.policy_kwargs must be an object")
    unknown = set(kw) - {"net_arch", "log_std_init", "use_sde"}
    if unknown:
        raise ValueError(f"hyperparameters.policy_kwargs: unknown keys "
                         f"{printable(', '.join(sorted(map(str, unknown))), 80)[1:-1]} (allowed: "
                         f"net_arch, log_std_init, use_sde)")
    if not isinstance(kw.get("use_sde", False), bool):
        raise ValueError("hyperparameters.policy_kwargs.use_sde must be true or false")
    arch = kw.get("net_arch", [])
    named = isinstance(arch, dict) and set(arch) <= {"pi", "vf", "qf"}
    lists = list(arch.values()) if named else [arch]
    for layers in lists:
        if (not isinstance(layers, list) or len(layers) > MAX_LAYERS or not all(
                isinstance(w, int) and not isinstance(w, bool) and 1 <= w <= MAX_WIDTH
                for w in layers)):
            raise ValueError(f"hyperparameters.policy_kwargs.net_arch must be at most "
                             f"{MAX_LAYERS} layers of 1..{MAX_WIDTH} units, got "
                             f"{printable(arch, 80)}")
    if "log_std_init" in kw and not json_number(kw["log_std_init"], -20, 5):
        raise ValueError("hyperparameters.policy_kwargs.log_std_init must be a number in "
                         "[-20, 5]")
    return kw


def check_path_card(card) -> dict:
    """A path agent's card checked field by field; ValueError names the field."""
    if not isinstance(card, dict):
        raise ValueError(f"a card must hold a JSON object, got a {type(card).__name__}")
    if card.get("schema") != SCHEMA:
        raise ValueError(f"not a path agent's card (schema {SCHEMA!r})")
    check_choice(card, "algo", tuple(ALGOS))
    check_choice(card, "basis", BASES)
    check_choice(card, "robot", PATH_ROBOTS)
    seed = card.get("seed")
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**32:
        raise ValueError(f"seed must be an integer in [0, 2^32), got {printable(seed, 40)}")
    lo, hi = RESIDUAL_SCALE_BOUNDS
    if not json_number(card.get("residual_scale"), lo, hi):
        raise ValueError(f"residual_scale must be a number in [{lo:g}, {hi:g}], got "
                         f"{printable(card.get('residual_scale'), 40)}")
    if card.get("kappa") is not None and not json_number(card["kappa"], *KAPPA_BOUNDS):
        raise ValueError(f"kappa must be a number in [{KAPPA_BOUNDS[0]:g}, {KAPPA_BOUNDS[1]:g}]")
    for key in ("decisions", "wall_time_s"):
        if not json_number(card.get(key), 0):
            raise ValueError(f"{key} must be a non-negative number")
    if not json_number(card.get("w_leakage", W_LEAKAGE), 0):
        raise ValueError("w_leakage must be a non-negative number")
    if card.get("reward", "return") not in REWARDS:
        raise ValueError(f"reward must be one of {', '.join(REWARDS)}, got "
                         f"{printable(card['reward'], 40)}")
    digest = card.get("weights_sha256")
    if not isinstance(digest, str) or not re.fullmatch(r"[0-9a-f]{64}", digest):
        raise ValueError("weights_sha256 must be 64 hex digits")
    hp = card.get("hyperparameters")
    if not isinstance(hp, dict):
        raise ValueError("hyperparameters must be an object")
    check_policy_kwargs(policy_kwargs(card))
    try:
        ritz = AugmentingMap.from_dict(card.get("ritz_map"))  # type: ignore[arg-type]
    except (ValueError, TypeError, KeyError) as err:
        raise ValueError(f"ritz_map: {err}") from None
    robot = make_robot(card["robot"])
    if ritz.n != robot.n or ritz.s != robot.n - robot.m:
        raise ValueError(f"ritz_map is for n = {ritz.n}, s = {ritz.s}, not for {card['robot']}")
    return card


def read_agent(folder: Path) -> PathAgent:
    """The agent in ``folder``; ValueError (one line) if its card is missing, unreadable, not a
    regular file of the folder (a symbolic link is refused), too large, fails
    :func:`check_path_card`, or does not match its weights (which are checked as safetensors
    where they are loaded, against the policy the card builds: :func:`load_policy`)."""
    data = read_agent_file(folder, CARD, MAX_CARD_BYTES)
    try:
        text = data.decode()
        card = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as err:
        raise ValueError(f"{CARD} is not valid JSON ({err})") from None
    try:
        check_path_card(card)
    except ValueError as err:
        raise ValueError(f"{CARD}: {err}") from None
    weights = read_agent_file(folder, WEIGHTS, MAX_WEIGHTS_BYTES)
    if card["weights_sha256"] != sha256_bytes(weights):
        raise ValueError(f"{WEIGHTS} does not match its card (interrupted run?)")
    name = f"{card['algo']}-{card['basis']}-s{card['seed']}"
    return PathAgent(name, re.sub(r"-s\d+$", "", name), str(folder), text)


def scan(root, robot: str) -> tuple[list[PathAgent], dict[str, str]]:
    """(agents, skipped): the complete path agents of ``robot`` in ``root`` (the latest run of
    each name), and {folder: why it was skipped} for the others (a crash between the two
    writes, a card that fails its checks or weights that do not match it, a symbolic link, an
    earlier run): never scored."""
    root = Path(root)
    if not root.is_dir():
        return [], {}
    found: dict[str, tuple[int, PathAgent]] = {}  # name -> (run, agent): the latest run wins
    skipped: dict[str, str] = {}
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        if not (folder / CARD).exists() and not (folder / WEIGHTS).exists():
            continue
        try:
            agent = read_agent(folder)
        except ValueError as err:
            skipped[str(folder)] = str(err)
            continue
        if agent.card["robot"] == robot:
            match = RUN.match(folder.name)
            run = int(match["run"]) if match else 0
            kept = found.get(agent.name)
            if kept is not None and kept[0] >= run:
                skipped[agent.folder] = f"superseded by {printable(kept[1].folder)}, a later run"
                continue
            if kept is not None:
                skipped[kept[1].folder] = f"superseded by {printable(agent.folder)}, a later run"
            found[agent.name] = (run, agent)
    agents = [agent for _, agent in sorted(found.values(), key=lambda ra: ra[1].folder)]
    return agents, skipped


def discover(root, robot: str) -> list[PathAgent]:
    """The agents of :func:`scan`, with a warning for each folder skipped."""
    agents, skipped = scan(root, robot)
    for folder, reason in skipped.items():
        warnings.warn(f"skipping path agent {folder}: {reason}", stacklevel=2)
    return agents


@lru_cache(maxsize=16)
def load_policy(folder: str, card_text: str):
    """The SB3 model of an agent, its policy tensors loaded from safetensors (no pickle);
    ValueError if they do not fit the card's policy (:func:`~.weights.load_weights`)."""
    require_rl()
    import torch

    torch.set_num_threads(1)
    card = json.loads(card_text)
    data = read_agent_file(folder, WEIGHTS, MAX_WEIGHTS_BYTES)
    if sha256_bytes(data) != card["weights_sha256"]:
        raise ValueError(f"{WEIGHTS} changed since its card was written")
    ritz = AugmentingMap.from_dict(card["ritz_map"])
    env = decision_env(card["robot"], ritz, residual_scale=card["residual_scale"],
                       blend=card["basis"] == "blend", step=card["basis"] == "step",
                       w_leakage=card.get("w_leakage", W_LEAKAGE), kappa=card.get("kappa"))
    hp: dict = {"policy_kwargs": policy_kwargs(card)}
    if card["algo"] == "sac":
        hp["buffer_size"] = 1
    try:
        model = build(card["algo"], env, hp, 0)
    except BUILD_ERRORS as err:
        raise build_error(err) from None
    load_weights(model.policy, data)
    return model
