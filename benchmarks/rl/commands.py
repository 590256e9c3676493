"""The command line of the path study: ``ikgym train-paths``, ``ikgym heldout``, ``ikgym tune``,
and the ``--seeds`` sweep of ``ikgym train``. Imports nothing heavy until a command runs."""

from __future__ import annotations


def seeds(text: str) -> list[int]:
    """``0,1,2`` or ``0-4`` -> a list of distinct non-negative seeds."""
    try:
        if "-" in text:
            lo, hi = (int(x) for x in text.split("-"))
            out = list(range(lo, hi + 1))
        else:
            out = [int(x) for x in text.split(",")]
    except ValueError:
        raise ValueError(f"--seeds must be like 0,1,2 or 0-4, got {text!r}") from None
    if not out or min(out) < 0 or len(set(out)) != len(out):
        raise ValueError(f"--seeds must be distinct non-negative integers, got {text!r}")
    return out


def executor_options(p) -> None:
    p.add_argument("--executor", default="local", choices=("local", "ray"),
                   help="local process pool (default) or ray (the scale extra)")
    p.add_argument("--address", help="Ray cluster to join: auto, host:port or ray://host:port "
                   "(default with --executor ray: a local Ray instance of --workers CPUs)")
    p.add_argument("--workers", type=int, help="parallel workers (default: up to 2)")


def train_seeds(args, train) -> list:
    """``ikgym train --seeds``: one agent per seed, mapped over the executor."""
    from ..executors import make_executor

    units = [(args.robot, args.algo, args.mode, args.task, args.timesteps, s, args.out, None,
              None, False) for s in seeds(args.seeds)]
    with make_executor(args.executor, args.workers, args.address) as pool:
        return pool.map(train, units)


def _train_paths(args) -> int:
    from ..executors import make_executor
    from .agents import require_rl

    require_rl()
    from .generalize import train_path_agent

    algos = args.algo.split(",")
    units = [(args.robot, a, s, args.basis, args.decisions, args.out) for a in algos
             for s in seeds(args.seeds)]
    with make_executor(args.executor, args.workers, args.address) as pool:
        for card, folder in pool.map(train_path_agent, units):
            print(f"{folder.name}: {card['decisions']} decisions ({card['env_steps']} env "
                  f"steps) in {card['wall_time_s']:.1f} s, {card['steps_per_second']:.0f} "
                  f"steps/s; final validation return {card['learning_curve'][-1][1]:.3f}")
    return 0


def _heldout(args) -> int:
    from .heldout import heldout, table

    rows, meta = heldout(args.robot, args.agents, args.out, args.paths, args.cycles,
                         args.executor, args.workers, args.address, args.test_set,
                         args.methods.split(",") if args.methods else None)
    print("\n".join(table(rows)))
    print(f"{meta['seconds']:.1f} s on {meta['workers']} {meta['executor']} workers; wrote "
          f"{args.out}/heldout.json and heldout.md (test set {meta['test_set']})")
    return 0


def _tune(args) -> int:
    from .agents import require_rl
    from .tune import tune

    require_rl()
    s = tune(args.robot, args.algo, args.n_trials, args.study, args.storage,
             args.workers or 1, args.executor, args.address, args.decisions, seed=args.seed,
             out=args.out)
    print(f"study {s['study']}: {s['trials']} trials ({s['complete']} complete, {s['pruned']} "
          f"pruned); best validation return {s['best_value']} with {s['best_params']}")
    return 0


def add_commands(sub) -> None:
    t = sub.add_parser("train-paths", help="train path-conditioned episode-mode agents "
                       "(rl extra): one residual per closed path, chosen from the path")
    t.add_argument("--robot", default="planar3r")
    t.add_argument("--algo", default="ppo", help="ppo, sac or ppo,sac")
    t.add_argument("--seeds", default="0", help="e.g. 0,1,2 or 0-4")
    t.add_argument("--basis", default="linear", help="linear (default), polynomial (degree "
                   "2), blend (the inverse alpha J^E# + (1 - alpha) J^DC#, every step) or step "
                   "(a residual every step, with an explicit repeatability term)")
    t.add_argument("--decisions", type=int, help="training budget: paths (one decision each) "
                   "for linear/polynomial, env steps for blend/step (default: n_timesteps of "
                   "hyperparams/<algo>.yml under paths-<basis>)")
    t.add_argument("--out", default="results/paths", help="agents folder (results/paths)")
    executor_options(t)
    t.set_defaults(run=_train_paths)

    h = sub.add_parser("heldout", help="score every method on held-out closed paths")
    h.add_argument("--robot", default="planar3r")
    h.add_argument("--agents", default="results/paths", help="path agents folder")
    h.add_argument("--out", default="results", help="output folder (heldout.json, .md)")
    h.add_argument("--paths", type=int, default=64, help="test paths (default 64)")
    h.add_argument("--cycles", type=int, default=3, help="cycles per path (default 3)")
    h.add_argument("--test-set", help="a test-set file (default <out>/heldout_paths_<robot>"
                   ".json, created on first use)")
    h.add_argument("--methods", help="only these methods / agent groups (plus ej-ritz, planner)")
    executor_options(h)
    h.set_defaults(run=_heldout)

    u = sub.add_parser("tune", help="Optuna search over path-agent hyperparameters")
    u.add_argument("--robot", default="planar3r")
    u.add_argument("--algo", default="ppo")
    u.add_argument("--n-trials", type=int, default=8)
    u.add_argument("--study", help="study name (default <robot>-<algo>-paths)")
    u.add_argument("--storage", help="sqlite:///tune.db, an RDB URL, or a journal file; "
                   "needed for --workers > 1")
    u.add_argument("--decisions", type=int, default=600, help="training episodes per trial")
    u.add_argument("--seed", type=int, default=0)
    u.add_argument("--out", default="results/tune")
    executor_options(u)
    u.set_defaults(run=_tune)
