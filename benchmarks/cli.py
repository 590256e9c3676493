"""The ``ikgym`` command line: ``ikgym fit``, ``ikgym bench`` and ``ikgym train``."""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from pathlib import Path

from ..fitting import BASES, Box, fit
from ..robots import ROBOTS as NAMED
from ..robots import MissingExtra, PlanarArm, Puma560, planar3r
from ..robots.presets import PRESETS
from .arguments import integer, number

ROBOTS = ("planar3r", "puma560", "planar", *PRESETS)
#: most links a planar robot may have (its inertia tensors grow as n^4)
MAX_LINKS = 32
#: exit code of a run stopped by Ctrl-C (128 + SIGINT), as shells report it
INTERRUPTED = 130

def _floats(text: str, name: str) -> list[float]:
    parts = text.split(",")
    if len(parts) > MAX_LINKS:
        raise ValueError(f"--{name} gives {len(parts)} values, more than the {MAX_LINKS} links "
                         f"ikgym models (its inertia tensors grow as n^4); give fewer")
    try:
        return [number(x) for x in parts]
    except argparse.ArgumentTypeError:
        raise ValueError(
            f"--{name} must be comma-separated numbers (plain decimals, e.g. 1,1,1); got {text!r}"
        ) from None


def make_robot(name: str, lengths: str | None = None, masses: str | None = None):
    """A robot from command-line words; ``planar`` takes any number of links."""
    if name == "puma560":
        if lengths is not None or masses is not None:
            raise ValueError("--lengths and --masses apply to planar robots, not puma560")
        return Puma560()
    if name == "planar3r":
        kw = {}
        if lengths is not None:
            kw["lengths"] = _floats(lengths, "lengths")
        if masses is not None:
            kw["masses"] = _floats(masses, "masses")
        robot = planar3r(**kw)
        if robot.n != 3:
            raise ValueError(f"planar3r has 3 links, got {robot.n} lengths; use --robot planar")
        return robot
    if name == "planar":
        if lengths is None:
            raise ValueError("--robot planar needs --lengths (one per link, e.g. 1,1,1,1)")
        ls = _floats(lengths, "lengths")
        ms = _floats(masses, "masses") if masses is not None else [1.0] * len(ls)
        if len(ms) != len(ls):
            raise ValueError(f"--masses gives {len(ms)} values for {len(ls)} links; give one "
                             f"per link")
        return PlanarArm(ls, ms)
    if name in PRESETS:  # URDF arms (robots extra)
        if lengths or masses:
            raise ValueError(f"--lengths and --masses apply to planar robots, not {name}")
        return NAMED[name]()
    raise ValueError(f"unknown robot {name!r}; choose one of {', '.join(ROBOTS)}")


def _save_path(text: str | None) -> Path | None:
    """``--save``, checked before any work: a file name in an existing folder."""
    if text is None:
        return None
    path = Path(text)
    if not text.strip() or text.endswith(("/", "\\")) or path.is_dir():
        raise ValueError(f"--save {text!r} is not a file name; give a file such as map.json")
    if not path.parent.is_dir():
        raise ValueError(f"--save {text!r}: folder {str(path.parent)!r} does not exist; "
                         f"create it or save elsewhere")
    return path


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
    save = _save_path(args.save)
    region = Box.parse(args.region) if args.region is not None else None
    with warnings.catch_warnings():  # said below in one line, without the warning's source line
        warnings.filterwarnings("ignore", "Ritz fit not converged", RuntimeWarning)
        report = fit(robot, args.basis, region, degree=args.degree, points=args.points,
                     rule=args.rule, tol=args.tol)
    if not report.converged:
        print(f"ikgym fit: warning: not converged: the coefficients still change by "
              f"{report.quadrature_error:.1e} at {report.points} points, more than the "
              f"tolerance; pass a larger --tol, or --points to fix the rule", file=sys.stderr)
    if save is not None:
        report.map.save(save)
    if args.json:
        print(json.dumps(_json_safe(report.to_dict()), allow_nan=False))
    else:
        print(f"Ritz fit of h(q) = c^T phi(q), {args.basis} basis, {robot!r}")
        print(report.summary())
        if save is not None:
            print(f"  saved to {args.save}")
    return 0


def _bench(args) -> int:
    from .bench import bench
    from .leaderboard import markdown

    methods = args.methods.split(",") if args.methods is not None else None
    rows, meta = bench(args.robot, methods, args.quick, args.out, args.workers, args.cycles,
                       args.seed, agents_dir=args.agents, force_workers=args.force_workers,
                       executor=args.executor, address=args.address, heldout=args.heldout,
                       paths_dir=args.path_agents)
    print(markdown(rows, meta))
    for folder, reason in meta["skipped_agents"].items():
        print(f"ikgym bench: skipped agent {folder}: {reason}", file=sys.stderr)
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
                         args.out, progress=not args.no_progress, n_envs=args.n_envs)
    asked = card["hyperparameters"]["n_timesteps"]
    rounded = (f", {asked} asked for, rounded up to whole "
               f"{'rollouts' if args.algo == 'ppo' else 'episodes'}"
               if card["timesteps"] != asked else "")
    print(f"trained {card['name']}: {card['timesteps']} env steps ({card['agent_steps']} agent "
          f"steps{rounded}) in {card['wall_time_s']:.1f} s, "
          f"{card['steps_per_second']:.0f} steps/s")
    print(f"deterministic return on the training env: {card['final_return']:.4f} "
          f"(Ritz baseline {card['ritz_return']:.4f})")
    print(f"wrote {folder}/{{policy.safetensors,card.json,model.zip}}; "
          f"`ikgym bench --agents {args.out}` scores it")
    return 0


class OneLineParser(argparse.ArgumentParser):
    """argparse with the CLI's one error style: one line naming the input, exit code 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _executor_options(p) -> None:
    p.add_argument("--executor", default="local", choices=("local", "ray"),
                   help="local process pool (default) or ray (the scale extra)")
    p.add_argument("--address", help="Ray cluster to join: auto, host:port or ray://host:port "
                   "(default with --executor ray: a local Ray instance of --workers CPUs)")


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="ikgym", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    f = sub.add_parser("fit", help="Ritz-fit an augmenting map h(q) (paper Section 4.2)")
    f.add_argument("--robot", default="planar3r", help=f"one of {', '.join(ROBOTS)}")
    f.add_argument("--lengths", help="link lengths for planar robots, e.g. 1,1,1")
    f.add_argument("--masses", help="link masses for planar robots, e.g. 1,1,1")
    f.add_argument("--basis", default="linear", help=f"one of {', '.join(BASES)}")
    f.add_argument("--degree", type=integer, default=2,
                   help="polynomial degree or Fourier order (default 2)")
    f.add_argument("--region", help="lo:hi per joint, e.g. 0:pi/2,0:pi/2,0:pi/2 "
                   "(default: the paper's (0, pi/2)^n)")
    f.add_argument("--points", type=integer,
                   help="quadrature points (default: refine until converged to --tol)")
    f.add_argument("--rule", default="auto",
                   help="auto (default: Duffy towards an edge where J is singular, Sobol where "
                   "the integrand jumps, else Gauss), gauss (tensor Gauss-Legendre), duffy or "
                   "sobol")
    f.add_argument("--tol", type=number,
                   help="coefficient tolerance of the refinement (default 1e-6 for the Gauss "
                   "and Duffy rules, 1e-5 for Sobol, whose error falls like 1/N)")
    f.add_argument("--save", help="write the fitted map to this JSON file")
    f.add_argument("--json", action="store_true", help="print one JSON object")
    f.set_defaults(run=_fit)

    b = sub.add_parser("bench", help="score every method on the paper's experiments")
    b.add_argument("--robot", default="all",
                   help="planar3r, puma560, panda (robots extra) or all (default: the 3R and PUMA)")
    b.add_argument("--methods", help="comma-separated method names (default: all)")
    b.add_argument("--quick", action="store_true",
                   help="2 cycles, 2 s hold, coarser fits: well under a minute")
    b.add_argument("--out", default="results", help="output folder (default results/)")
    b.add_argument("--workers", type=integer,
                   help="parallel processes (default: up to 2; at most the machine's cores)")
    b.add_argument("--force-workers", action="store_true",
                   help="allow more --workers than the machine has cores")
    b.add_argument("--cycles", type=integer, help="closed cycles K (default 10, quick 2)")
    b.add_argument("--seed", type=integer, default=0)
    b.add_argument("--agents", help="folder of trained agents to score beside the baselines "
                   "(default <out>/agents; written by ikgym train)")
    b.add_argument("--heldout", type=integer, default=0, metavar="N",
                   help="also score every method on N held-out closed paths (64: the path "
                   "study's set; adds heldout_leakage, heldout_drift_K, planner_fraction)")
    b.add_argument("--path-agents", help="path agents scored with --heldout (default "
                   "<out>/paths; written by ikgym train-paths)")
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
    t.add_argument("--timesteps", type=integer,
                   help="environment steps (default: n_timesteps in benchmarks/rl/hyperparams)")
    t.add_argument("--seed", type=integer, default=0)
    t.add_argument("--out", default="results/agents",
                   help="agents folder (default results/agents/); one numbered folder per run, "
                   "<robot>-<algo>-<mode>-<task>-s<seed>_<k>")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.add_argument("--n-envs", type=integer, default=1,
                   help="envs stepped together in one native vector env (step mode; default 1)")
    t.add_argument("--seeds", help="train one agent per seed (e.g. 0,1,2,3,4 or 0-4) on "
                   "--executor instead of --seed")
    _executor_options(t)
    t.add_argument("--workers", type=integer,
                   help="parallel workers for --seeds (default: up to 2)")
    t.set_defaults(run=_train)
    from .rl.commands import add_commands

    add_commands(sub)
    from .report import add_command

    add_command(sub)
    return p


def main(argv=None) -> int:
    """Run one command; a user-facing error is one line on stderr and exit code 2, Ctrl-C one
    line and exit code 130 (earlier results are left as they were)."""
    args = parser().parse_args(argv)
    try:
        return args.run(args)
    except (ValueError, OSError, MissingExtra) as err:
        message = " ".join(str(err).split()) or type(err).__name__
        print(f"ikgym {args.command}: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ikgym {args.command}: interrupted; nothing written, earlier results untouched",
              file=sys.stderr)
        return INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
