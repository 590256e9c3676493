"""The command line of the path study: ``ikgym train-paths``, ``ikgym heldout``, ``ikgym tune``,
and the ``--seeds`` sweep of ``ikgym train``. Imports nothing heavy until a command runs."""

from __future__ import annotations

import sys

from ..arguments import DECISIONS, N_TRIALS, SEED, bounded, executor_options, seed_list
from ..arguments import folder as out_folder
from . import PATH_ROBOTS, REWARDS

#: the robots with held-out paths (the Panda's sampler exists; no path agent trains on it)
HELDOUT_ROBOTS = (*PATH_ROBOTS, "panda")


def seeds(text: str) -> list[int]:
    """``0,1,2`` or ``0-4`` -> a list of distinct seeds (:func:`..arguments.seed_list`)."""
    return seed_list(text)


def train_seeds(args, train) -> list:
    """``ikgym train --seeds``: one agent per seed, mapped over the executor."""
    from ..executors import make_executor

    units = [(args.robot, args.algo, args.mode, args.task, args.timesteps, s, args.out, None,
              None, False) for s in seeds(args.seeds)]
    from ..pool import check_workers

    workers = check_workers(args.workers, args.force_workers)
    with make_executor(args.executor, workers, args.address) as pool:
        return pool.map(train, units)


#: most decisions per step ``--n-envs`` takes
MAX_DECISION_ROWS = 1024


def train_path_unit(robot, algo, seed, basis, decisions, out, n_envs, plant=None,
                    reward="return"):
    """One ``ikgym train-paths`` agent (positional: the executors submit ``*args``)."""
    from .generalize import train_path_agent

    return train_path_agent(robot, algo, seed, basis, decisions, out, n_envs=n_envs,
                            plant=plant, reward=reward)


def _train_paths(args) -> int:
    from ..executors import make_executor
    from ..pool import check_workers
    from .agents import require_rl

    require_rl()
    workers = check_workers(args.workers, args.force_workers)
    algos = args.algo.split(",")
    units = [(args.robot, a, s, args.basis, args.decisions, args.out, args.n_envs, args.plant,
              args.reward) for a in algos for s in seeds(args.seeds)]
    from concurrent.futures import as_completed

    from tqdm.auto import tqdm

    with make_executor(args.executor, workers, args.address) as pool:
        futures = [pool.submit(train_path_unit, *unit) for unit in units]
        bar = tqdm(as_completed(futures), total=len(futures), desc="ikgym train-paths",
                   unit="agent", disable=not sys.stderr.isatty())
        for future in bar:
            card, run = future.result()
            bar.write(f"{run.name}: {card['decisions']} decisions ({card['env_steps']} env "
                      f"steps) in {card['wall_time_s']:.1f} s, {card['steps_per_second']:.0f} "
                      f"steps/s; final validation return {card['learning_curve'][-1][1]:.3f}")
    return 0


def _heldout(args) -> int:
    from ...robots.validation import printable
    from .heldout import heldout, table

    rows, meta = heldout(args.robot, args.agents, args.out, args.paths, args.cycles,
                         args.executor, args.workers, args.address, args.test_set,
                         args.methods.split(",") if args.methods else None,
                         progress=sys.stderr.isatty(),  # no bars in a log or a pipe
                         force_workers=args.force_workers)
    print("\n".join(table(rows)))
    for what, reason in meta["skipped"].items():  # one line each, as ikgym bench says it
        print(f"ikgym heldout: skipped {printable(what)}: {' '.join(reason.split())}",
              file=sys.stderr)
    print(f"{meta['seconds']:.1f} s on {meta['workers']} {meta['executor']} workers; wrote "
          f"{args.out}/heldout.json and heldout.md (test set {meta['test_set']})")
    return 0


def _tune(args) -> int:
    from .agents import require_rl
    from .tune import tune

    require_rl()
    s = tune(args.robot, args.algo, args.n_trials, args.study, args.storage,
             args.workers or 1, args.executor, args.address, args.decisions, seed=args.seed,
             out=args.out, progress=sys.stderr.isatty(), force_workers=args.force_workers)
    print(f"study {s['study']}: {s['trials']} trials ({s['complete']} complete, {s['pruned']} "
          f"pruned); best validation return {s['best_value']} with {s['best_params']}")
    return 0


def add_commands(sub) -> None:
    t = sub.add_parser("train-paths", help="train path-conditioned episode-mode agents "
                       "(rl extra): one residual per closed path, chosen from the path",
                       description="Train agents that choose one residual on the Ritz "
                       "coefficients per closed path, from the path's features, on paths drawn "
                       "from the training distribution (never the test sets); write each "
                       "agent's weights (safetensors) and card under --out. Needs the rl extra.")
    t.add_argument("--robot", default="planar3r", choices=PATH_ROBOTS,
                   help="planar3r (default) or puma560")
    t.add_argument("--algo", default="ppo", help="ppo (default), sac or ppo,sac (one agent per "
                   "algorithm and seed)")
    t.add_argument("--seeds", default="0", help="seeds, e.g. 0,1,2 or 0-4 (default 0)")
    t.add_argument("--basis", default="linear", help="linear (default), polynomial (degree "
                   "2), blend (the inverse alpha J^E# + (1 - alpha) J^DC#, every step) or step "
                   "(a residual every step, with an explicit repeatability term)")
    t.add_argument("--decisions", type=DECISIONS, help="training budget: paths (one decision each) "
                   "for linear/polynomial, env steps for blend/step (default: n_timesteps of "
                   "hyperparams/<algo>.yml under paths-<basis>)")
    t.add_argument("--n-envs", type=bounded(1, MAX_DECISION_ROWS),
                   help=f"decisions per step, run as one batch of vector-env rows "
                   f"(linear/polynomial; 1..{MAX_DECISION_ROWS}; must divide PPO's n_steps; "
                   f"default: n_envs of hyperparams/<algo>.yml, else 1)")
    t.add_argument("--out", default="results/paths", type=out_folder,
                   help="agents folder (results/paths); each run a new numbered folder")
    t.add_argument("--plant", choices=[f"{r}-mismatch" for r in PATH_ROBOTS],
                   help="train on this plant (the robot's model mismatch: other masses and a "
                        "payload, the same kinematics) while the residual stays on the model's "
                        "Ritz map, as learning on the real system would")
    t.add_argument("--reward", default="return", choices=REWARDS,
                   help="what a decision earns: return (default), the cycle's tracking and "
                   "leakage return at dt 0.1 s; metric, the held-out test's score at its step "
                   "(3 cycles at 0.05 s; a failure to close earns -100, else the leakage "
                   "term; linear/polynomial)")
    executor_options(t)
    t.set_defaults(run=_train_paths)

    h = sub.add_parser("heldout", help="score every method on held-out closed paths",
                       description="Score every method (the inverses, the Ritz maps, the "
                       "planner, the amortised models, the path agents of --agents) on the "
                       "published held-out test sets of closed paths, on the model set and the "
                       "shifted set; write heldout.json and heldout.md under --out.")
    h.add_argument("--robot", default="planar3r", choices=HELDOUT_ROBOTS,
                   help="planar3r (default), puma560 or panda (robots extra; its paths score "
                        "the baselines, the planner and the amortised models)")
    h.add_argument("--agents", default="results/paths", type=out_folder, help="path agents folder")
    h.add_argument("--out", default="results", type=out_folder,
                   help="output folder (heldout.json, .md)")
    h.add_argument("--paths", type=bounded(1, 4096), default=64,
                   help="test paths (default 64, at most 4096)")
    h.add_argument("--cycles", type=bounded(1, 100), default=3,
                   help="cycles per path (default 3, at most 100)")
    h.add_argument("--test-set", help="a test-set file (default <out>/heldout_paths_<robot>"
                   ".json, created on first use)")
    h.add_argument("--methods", help="only these methods / agent groups (plus ej-ritz, planner)")
    executor_options(h)
    h.set_defaults(run=_heldout)

    u = sub.add_parser("tune", help="Optuna search over path-agent hyperparameters (rl and "
                       "scale extras)",
                       description="Search the path agents' hyperparameters with Optuna on "
                       "validation paths (never the test sets), each trial a short training "
                       "run; the study lives in a storage file under --out. Needs the rl and "
                       "scale extras.")
    u.add_argument("--robot", default="planar3r", choices=PATH_ROBOTS,
                   help="planar3r (default) or puma560")
    u.add_argument("--algo", default="ppo", choices=("ppo", "sac"), help="ppo (default) or sac")
    u.add_argument("--n-trials", type=N_TRIALS, default=8,
                   help="Optuna trials in total, shared by the workers (default 8)")
    u.add_argument("--study", help="study name: letters, digits, . _ - (default "
                   "<robot>-<algo>-paths)")
    u.add_argument("--storage", help="a file under --out that the workers share: "
                   "sqlite:///tune.db (or tune.db) or an Optuna journal file (tune.log); "
                   "needed for --workers > 1")
    u.add_argument("--decisions", type=DECISIONS, default=600,
                   help="training episodes per trial")
    u.add_argument("--seed", type=SEED, default=0,
                   help="seed of the TPE sampler and of the trials' agents (default 0)")
    u.add_argument("--out", default="results/tune", type=out_folder,
                   help="output folder of the summary and the storage (default results/tune)")
    executor_options(u)
    u.set_defaults(run=_tune)
