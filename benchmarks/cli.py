"""The ``ikgym`` command line: ``ikgym fit``, ``ikgym bench`` and ``ikgym train``."""

from __future__ import annotations

import argparse
import json
import math
import sys

from ..fitting import BASES, Box, fit
from ..robots import MissingExtra, PlanarArm, Puma560, planar3r

ROBOTS = ("planar3r", "puma560", "planar")


def _floats(text: str, name: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise ValueError(
            f"--{name} must be comma-separated numbers, e.g. 1,1,1; got {text!r}"
        ) from None


def make_robot(name: str, lengths: str | None = None, masses: str | None = None):
    """A robot from command-line words; ``planar`` takes any number of links."""
    if name == "puma560":
        if lengths or masses:
            raise ValueError("--lengths and --masses apply to planar robots, not puma560")
        return Puma560()
    if name == "planar3r":
        kw = {}
        if lengths:
            kw["lengths"] = _floats(lengths, "lengths")
        if masses:
            kw["masses"] = _floats(masses, "masses")
        robot = planar3r(**kw)
        if robot.n != 3:
            raise ValueError(f"planar3r has 3 links, got {robot.n} lengths; use --robot planar")
        return robot
    if name == "planar":
        if not lengths:
            raise ValueError("--robot planar needs --lengths (one per link, e.g. 1,1,1,1)")
        ls = _floats(lengths, "lengths")
        ms = _floats(masses, "masses") if masses else [1.0] * len(ls)
        return PlanarArm(ls, ms)
    raise ValueError(f"unknown robot {name!r}; choose one of {', '.join(ROBOTS)}")


def _json_safe(value):
    """Non-finite floats become null: strict JSON has no NaN or Infinity (e.g. the quadrature
    error of a fit that had no coarser rule to compare against)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def _fit(args) -> int:
    robot = make_robot(args.robot, args.lengths, args.masses)
    region = Box.parse(args.region) if args.region else None
    report = fit(robot, args.basis, region, degree=args.degree, points=args.points,
                 rule=args.rule, tol=args.tol)
    if args.save:
        report.map.save(args.save)
    if args.json:
        print(json.dumps(_json_safe(report.to_dict()), allow_nan=False))
    else:
        print(f"Ritz fit of h(q) = c^T phi(q), {args.basis} basis, {robot!r}")
        print(report.summary())
        if args.save:
            print(f"  saved to {args.save}")
    return 0


def _bench(args) -> int:
    from .bench import bench
    from .leaderboard import markdown

    methods = args.methods.split(",") if args.methods else None
    rows, meta = bench(args.robot, methods, args.quick, args.out, args.workers, args.cycles,
                       args.seed, agents_dir=args.agents, executor=args.executor,
                       address=args.address)
    print(markdown(rows, meta))
    print("time per scenario [s]: " + ", ".join(
        f"{k} {v:.2f}" for k, v in meta["scenario_seconds"].items()))
    print(f"wrote leaderboard.md, leaderboard.csv, leaderboard.json and figures to {args.out}/")
    return 0


def _train(args) -> int:
    from .rl.agents import require_rl

    require_rl()  # before any work: says how to install the rl extra
    from .rl.train import train

    if args.seeds:
        from .rl.commands import train_seeds

        for card, folder in train_seeds(args, train):
            print(f"trained {card['name']}: {card['timesteps']} env steps in "
                  f"{card['wall_time_s']:.1f} s; return {card['final_return']:.4f} (Ritz "
                  f"{card['ritz_return']:.4f}); wrote {folder}")
        return 0
    card, folder = train(args.robot, args.algo, args.mode, args.task, args.timesteps, args.seed,
                         args.out, progress=not args.no_progress)
    print(f"trained {card['name']}: {card['timesteps']} env steps ({card['agent_steps']} agent "
          f"steps) in {card['wall_time_s']:.1f} s, {card['steps_per_second']:.0f} steps/s")
    print(f"deterministic return on the training env: {card['final_return']:.4f} "
          f"(Ritz baseline {card['ritz_return']:.4f})")
    print(f"wrote {folder}/{{model.zip,card.json}}; `ikgym bench --agents {args.out}` scores it")
    return 0


def _executor_options(p) -> None:
    p.add_argument("--executor", default="local", choices=("local", "ray"),
                   help="local process pool (default) or ray (the scale extra)")
    p.add_argument("--address", help="Ray cluster to join: auto, host:port or ray://host:port "
                   "(default with --executor ray: a local Ray instance of --workers CPUs)")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ikgym", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    f = sub.add_parser("fit", help="Ritz-fit an augmenting map h(q) (paper Section 4.2)")
    f.add_argument("--robot", default="planar3r", help=f"one of {', '.join(ROBOTS)}")
    f.add_argument("--lengths", help="link lengths for planar robots, e.g. 1,1,1")
    f.add_argument("--masses", help="link masses for planar robots, e.g. 1,1,1")
    f.add_argument("--basis", default="linear", help=f"one of {', '.join(BASES)}")
    f.add_argument("--degree", type=int, default=2,
                   help="polynomial degree or Fourier order (default 2)")
    f.add_argument("--region", help="lo:hi per joint, e.g. 0:pi/2,0:pi/2,0:pi/2 "
                   "(default: the paper's (0, pi/2)^n)")
    f.add_argument("--points", type=int,
                   help="quadrature points (default: refine until converged to --tol)")
    f.add_argument("--rule", default="auto",
                   help="auto (default: Gauss where the integrand is smooth, else Sobol), "
                   "gauss (tensor Gauss-Legendre) or sobol")
    f.add_argument("--tol", type=float, default=1e-6,
                   help="coefficient tolerance of the refinement (default 1e-6)")
    f.add_argument("--save", help="write the fitted map to this JSON file")
    f.add_argument("--json", action="store_true", help="print one JSON object")
    f.set_defaults(run=_fit)

    b = sub.add_parser("bench", help="score every method on the paper's experiments")
    b.add_argument("--robot", default="all", help="planar3r, puma560 or all (default)")
    b.add_argument("--methods", help="comma-separated method names (default: all)")
    b.add_argument("--quick", action="store_true",
                   help="2 cycles, 2 s hold, coarser fits: well under a minute")
    b.add_argument("--out", default="results", help="output folder (default results/)")
    b.add_argument("--workers", type=int, help="parallel processes (default: up to 2)")
    b.add_argument("--cycles", type=int, help="closed cycles K (default 10, quick 2)")
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--agents", help="folder of trained agents to score beside the baselines "
                   "(default <out>/agents; written by ikgym train)")
    _executor_options(b)
    b.set_defaults(run=_bench)

    t = sub.add_parser(
        "train", help="train an SB3 agent on the residual Ritz coefficients (rl extra)",
        description="Train a stable-baselines3 agent whose action is a residual on the Ritz "
        "coefficients, h(q) = (c* + 0.1 a)^T phi(q) (inverse 'ej'), and save the model and a "
        "JSON card. Needs the rl extra: pip install 'ikgym[rl]'.")
    t.add_argument("--robot", default="planar3r", help="planar3r (default) or puma560")
    t.add_argument("--algo", default="ppo", help="ppo (default) or sac")
    t.add_argument("--mode", default="episode",
                   help="episode (default): one residual per episode, a true extended Jacobian, "
                   "repeatable; step: a new residual every step, state-dependent, repeatability "
                   "not guaranteed")
    t.add_argument("--task", default="cycle",
                   help="cycle (default; one closed cycle per training episode, closure "
                   "penalised) or reach (the paper's IK run)")
    t.add_argument("--timesteps", type=int,
                   help="environment steps (default: the table in ikgym.benchmarks.rl.train)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--out", default="results/agents",
                   help="agents folder (default results/agents/); one subfolder per agent")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.add_argument("--seeds", help="train one agent per seed (e.g. 0,1,2,3,4 or 0-4) on "
                   "--executor instead of --seed")
    _executor_options(t)
    t.add_argument("--workers", type=int, help="parallel workers for --seeds (default: up to 2)")
    t.set_defaults(run=_train)
    from .rl.commands import add_commands

    add_commands(sub)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.run(args)
    except (ValueError, OSError, MissingExtra) as err:
        print(f"ikgym {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
