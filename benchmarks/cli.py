"""The ``ikgym`` command line: ``fit``, ``bench``, ``compare``, ``train``, ``train-paths``,
``heldout``, ``tune`` and ``compile`` (``python -m ikgym`` is the same)."""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from pathlib import Path

# only light modules here: the parser of every command is built at each start (ikgym --version
# included), so what a command needs to run (numba's models, the fit, gymnasium) is imported in it
from ikgym.__main__ import INTERRUPTED

from ..fitting.bases import BASES
from ..fitting.files import Interrupted, output_folder, under
from ..robots.extras import MissingExtra
from ..robots.presets import PRESETS
from ..robots.validation import printable
from . import __version__
from .arguments import N_ENVS, SEED, executor_options, integer, number
from .arguments import folder as out_folder
from .pool import Terminated, terminate_cleanly

ROBOTS = ("planar3r", "puma560", "planar", *PRESETS)
#: most links a planar robot may have (its inertia tensors grow as n^4)
MAX_LINKS = 32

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
    from ..robots import ROBOTS as NAMED
    from ..robots import PlanarArm, Puma560, planar3r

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


def mjcf_arm(args):
    """``ikgym fit --mjcf FILE --joints ... --site S | --body B --task T``'s arm."""
    from ..robots import MjcfArm

    if args.robot != "planar3r" or args.lengths or args.masses:
        raise ValueError("--mjcf gives the arm: leave out --robot, --lengths and --masses")
    joints = None if args.joints is None else [j.strip() for j in args.joints.split(",")]
    return MjcfArm(args.mjcf, site=args.site, body=args.body, joints=joints, task=args.task)


def _save_path(text: str | None, out: str) -> Path | None:
    """``--save``, checked before any work: a file name under ``--out`` (created if needed)."""
    if text is None:
        return None
    path = under(out, text, "--save")
    if text.endswith(("/", "\\")) or path.is_dir():
        raise ValueError(f"--save {printable(text)} is not a file name; give a file such as "
                         f"map.json")
    output_folder(path.parent)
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
    from ..fitting import Box, fit

    robot = (mjcf_arm(args) if args.mjcf is not None
             else make_robot(args.robot, args.lengths, args.masses))
    save = _save_path(args.save, args.out)
    region = Box.parse(args.region) if args.region is not None else None
    with warnings.catch_warnings():  # said below in one line, without the warning's source line
        warnings.filterwarnings("ignore", "Ritz fit not converged", RuntimeWarning)
        report = fit(robot, args.basis, region, degree=args.degree, points=args.points,
                     rule=args.rule, tol=args.tol,
                     progress=not args.quiet and sys.stderr.isatty())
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
            print(f"  saved to {printable(str(save))}")
    return 0


def _bench(args) -> int:
    from .bench import bench, bench_paths
    from .leaderboard import markdown

    methods = args.methods.split(",") if args.methods is not None else None
    progress = not args.no_progress and sys.stderr.isatty()
    suite = args.suite or ("paper-quick-v1" if args.quick else "paper-v1")
    if suite.startswith("heldout"):
        for res in bench_paths(suite, args.robot if args.robot != "all" else "planar3r",
                               methods, args.out, args.workers, args.method or (), args.paths,
                               args.time_limit, progress, args.force_workers, args.executor,
                               args.address):
            print(f"{printable(res.method)[1:-1]} on {res.suite}, {res.robot}: " + "; ".join(
                f"{name}: failure rate {row['failure_rate']:.3f}, median leakage "
                f"{'-' if row['leakage_median'] is None else format(row['leakage_median'], '.4g')}"
                for name, row in res.summary.items()))
        print(f"wrote the results files to {printable(str(args.out))}")
        return 0
    if suite not in ("paper-v1", "paper-quick-v1"):
        raise ValueError(f"unknown suite {printable(suite)}; choose paper-v1, paper-quick-v1 "
                         f"or heldout-v1")
    quick = args.quick or suite == "paper-quick-v1"
    rows, meta = bench(args.robot, methods, quick, args.out, args.workers, args.cycles,
                       args.seed, agents_dir=args.agents, force_workers=args.force_workers,
                       executor=args.executor, address=args.address, heldout=args.heldout,
                       paths_dir=args.path_agents, progress=progress,
                       method_specs=args.method or (), time_limit=args.time_limit,
                       rest=args.rest)
    print(markdown(rows, meta))
    for folder, reason in meta["skipped_agents"].items():
        print(f"ikgym bench: skipped agent {printable(folder)}: {printable(reason)[1:-1]}",
              file=sys.stderr)
    print("time per scenario [s]: " + ", ".join(
        f"{k} {v:.2f}" for k, v in meta["scenario_seconds"].items()))
    out = Path(args.out) / "panda" if args.robot == "panda" else Path(args.out)
    print(f"wrote leaderboard.md, leaderboard.csv, leaderboard.json and figures to "
          f"{printable(str(out))}")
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
                         args.out, progress=not args.no_progress and sys.stderr.isatty(),
                         n_envs=args.n_envs)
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


DESCRIPTION = ("Gymnasium environments and benchmarks for redundancy resolution: fit an extended "
               "Jacobian that approximates the dynamically consistent inverse (Ritz method), "
               "score every inverse on the paper's experiments, train agents that choose it.")
EPILOG = "Run ikgym COMMAND --help for the options of a command."


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="ikgym", description=DESCRIPTION, epilog=EPILOG)
    p.add_argument("--version", action="version", version=f"ikgym {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND",
                           title="commands")
    f = sub.add_parser("fit", help="Ritz-fit an augmenting map h(q) (paper Section 4.2)",
                       description="Fit h(q) = c^T phi(q) by the Ritz method so that the "
                       "extended Jacobian [J; Dh] approximates the dynamically consistent "
                       "inverse over a box of joints (paper Section 4.2, eq. (21)); print c and "
                       "the fit's report.")
    f.add_argument("--robot", default="planar3r", help=f"one of {', '.join(ROBOTS)}")
    f.add_argument("--lengths", help="link lengths for planar robots, e.g. 1,1,1")
    f.add_argument("--masses", help="link masses for planar robots, e.g. 1,1,1")
    f.add_argument("--mjcf", metavar="FILE",
                   help="fit the arm of a MuJoCo model instead of --robot (robots extra): its "
                   "--joints, the task of --site or --body")
    f.add_argument("--joints", help="with --mjcf: comma-separated joint names, in the order of q "
                   "(default: every joint of the model)")
    f.add_argument("--site", help="with --mjcf: the site of the hand")
    f.add_argument("--body", help="with --mjcf: the body of the hand (instead of --site)")
    f.add_argument("--task", default="position", choices=("position", "pose"),
                   help="with --mjcf: the hand's position (m = 3, default) or pose (m = 6)")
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
    f.add_argument("--save", help="write the fitted map to this JSON file under --out")
    f.add_argument("--out", default="results", type=out_folder,
                   help="output folder of --save (default results/)")
    f.add_argument("--json", action="store_true",
                   help="print one JSON object (coefficients as the (p, s) nested list of c) "
                   "instead of the summary")
    f.add_argument("--quiet", action="store_true",
                   help="no progress bar (shown on stderr when it is a terminal)")
    f.set_defaults(run=_fit)

    b = sub.add_parser("bench", help="score every method on the paper's experiments",
                       description="Score every method (the inverses, the Ritz maps, trained "
                       "agents) on the paper's IK run, closed cycles and hold (Section 5) and "
                       "write the leaderboard (md, csv, json) and figures to --out.")
    b.add_argument("--robot", default="all",
                   help="planar3r, puma560, panda, panda-mjcf (robots extra) or all (default: the "
                        "3R and PUMA)")
    b.add_argument("--methods", help="comma-separated method names (default: all)")
    b.add_argument("--quick", action="store_true",
                   help="2 cycles, 2 s hold, coarser fits: well under a minute")
    b.add_argument("--out", default="results", type=out_folder,
                   help="output folder (default results/; --robot panda: results/panda/)")
    b.add_argument("--cycles", type=integer, help="closed cycles K (default 10, quick 2)")
    b.add_argument("--rest", type=number, default=0.0, metavar="S",
                   help="seconds the cycle holds its start after the K cycles (0, 2 or 4): adds "
                   "repeatability_drift_rest, where a lag has settled and drift stays")
    b.add_argument("--seed", type=SEED, default=0,
                   help="seed of the scenarios' random draws, in [0, 2^32) (default 0)")
    b.add_argument("--agents", help="folder of trained agents to score beside the baselines "
                   "(default <out>/agents; written by ikgym train)")
    b.add_argument("--heldout", type=integer, default=0, metavar="N",
                   help="also score every method on N held-out closed paths (64: the path "
                   "study's set; adds heldout_leakage, heldout_drift_K, planner_fraction)")
    b.add_argument("--path-agents", help="path agents scored with --heldout (default "
                   "<out>/paths; written by ikgym train-paths)")
    b.add_argument("--method", action="append", metavar="MODULE:ATTR",
                   help="score your own method: an object with name and velocity(q, y_d, "
                   "yd_dot), a class or a factory, imported from sys.path and the current "
                   "folder (repeatable; see docs 'Benchmark your method')")
    b.add_argument("--suite", help="paper-v1 (default), paper-quick-v1 (the same as --quick) "
                   "or heldout-v1 (the held-out closed paths: name the methods with --method "
                   "and/or --methods; writes a results file per method)")
    b.add_argument("--paths", type=integer, metavar="N",
                   help="with --suite heldout-v1: the first N paths of each set (default 64)")
    b.add_argument("--time-limit", type=number, default=600.0, metavar="S",
                   help="seconds one run of a method may take before it is a failure (default "
                   "600)")
    b.add_argument("--no-progress", action="store_true",
                   help="no progress bars (there are none when stderr is not a terminal)")
    executor_options(b)
    b.set_defaults(run=_bench)

    c = sub.add_parser("compare", help="place your results beside the published rows",
                       description="Print a results file's row (from ikgym bench --method or "
                       "evaluate().save) beside every published row of its suite and robot, "
                       "with paired per-path tests on the held-out suite, and write a plot of "
                       "the per-path leakage (PNG).")
    c.add_argument("results", help="a results file, e.g. results/mine.heldout-v1.planar3r.json")
    c.add_argument("--published",
                   help="folder of the published results (default: the checkout's "
                   "docs/results)")
    c.add_argument("--plot", help="the plot's path (default: beside the results file, .png)")
    c.add_argument("--json", action="store_true", help="print the comparison as JSON")
    c.set_defaults(run=_compare)

    t = sub.add_parser(
        "train", help="train an SB3 agent on the residual Ritz coefficients (rl extra)",
        description="Train a stable-baselines3 agent whose action is a residual on the Ritz "
        "coefficients, h(q) = (c* + 0.1 a)^T phi(q) (inverse 'ej'), and save the model and a "
        "JSON card. Needs the rl extra (pip install 'ikgym[rl]'; in a checkout pip install -e "
        "'.[rl]').")
    t.add_argument("--robot", default="planar3r", choices=("planar3r", "puma560"),
                   help="planar3r (default) or puma560")
    t.add_argument("--algo", default="ppo", choices=("ppo", "sac"), help="ppo (default) or sac")
    t.add_argument("--mode", default="episode",
                   help="episode (default): one residual per episode, a true extended Jacobian, "
                   "repeatable; step: a new residual every step, state-dependent, repeatability "
                   "not guaranteed")
    t.add_argument("--task", default="cycle",
                   help="cycle (default; one closed cycle per training episode, closure "
                   "penalised) or reach (the paper's IK run)")
    t.add_argument("--timesteps", type=integer,
                   help="environment steps (default: n_timesteps in benchmarks/rl/hyperparams)")
    t.add_argument("--seed", type=SEED, default=0,
                   help="seed of the agent and its environment, in [0, 2^32) (default 0)")
    t.add_argument("--out", default="results/agents", type=out_folder,
                   help="agents folder (default results/agents/); one numbered folder per run, "
                   "<robot>-<algo>-<mode>-<task>-s<seed>_<k>")
    t.add_argument("--no-progress", action="store_true",
                   help="no progress bar (there is none when stderr is not a terminal)")
    t.add_argument("--n-envs", type=N_ENVS, default=1,
                   help="envs stepped together in one native vector env (step mode; default 1)")
    t.add_argument("--seeds", help="train one agent per seed (e.g. 0,1,2,3,4 or 0-4) on "
                   "--executor instead of --seed")
    executor_options(t)  # for --seeds
    t.set_defaults(run=_train)
    c = sub.add_parser("compile", help="compile the env and path-planner kernels now (numba; "
                       "cached for later runs) instead of at their first call",
                       description="Compile (or load from numba's cache) the env's entry "
                       "kernels and the held-out planner's two, and say for each what it did and "
                       "how long it took. Envs made by gym.make never wait for this: they step "
                       "on numpy while a kernel compiles in the background.")
    c.set_defaults(run=_compile)
    from .rl.commands import add_commands

    add_commands(sub)
    from .report import add_command

    add_command(sub)
    return p


def _compare(args) -> int:
    from .protocol.compare import dumps, markdown
    from .protocol.results import Results

    results = Results.load(args.results)
    plot = args.plot or str(Path(args.results).with_suffix(".png"))
    comparison = results.compare(args.published, plot if results.suite.startswith("heldout")
                                 else None)
    print(dumps(comparison) if args.json else markdown(comparison))
    return 0


def _compile(args) -> int:
    from ..envs.warmup import compile_kernels
    from .paths import continuation

    skipped: dict[str, str] = {}
    for k in compile_kernels(skipped=skipped) + continuation.compile_kernels():
        how = "loaded from the cache" if k.from_cache else "compiled"
        where = k.cache_folder or "no cache: every process compiles"
        print(f"{k.kernel}: {how} in {k.seconds:.1f} s ({k.specialisations} specialisation"
              f"{'s' * (k.specialisations != 1)}; {where})")
    for name, why in skipped.items():
        print(f"{name}: skipped ({why})")
    return 0


def main(argv=None) -> int:
    """Run one command; a user-facing error is one line on stderr and exit code 2, Ctrl-C one
    line and exit code 130, SIGTERM or SIGHUP one line and 128 + the signal (earlier results are
    left as they were; locks and temporary files are removed on every one of these paths)."""
    try:
        args = parser().parse_args(argv)
    except KeyboardInterrupt:
        print("ikgym: interrupted while starting; nothing was run", file=sys.stderr)
        return INTERRUPTED
    try:
        with terminate_cleanly():
            return args.run(args)
    except Terminated as err:
        print(f"ikgym {args.command}: terminated by {err}", file=sys.stderr)
        return 128 + err.signum
    except (ValueError, OSError, MissingExtra) as err:
        message = " ".join(str(err).split()) or type(err).__name__
        message = "".join(c if c.isprintable() else repr(c)[1:-1] for c in message)
        print(f"ikgym {args.command}: error: {message}", file=sys.stderr)
        return 2
    except Interrupted as err:
        print(f"ikgym {args.command}: interrupted; {err}", file=sys.stderr)
        return INTERRUPTED
    except KeyboardInterrupt:
        print(f"ikgym {args.command}: interrupted; nothing written, earlier results untouched",
              file=sys.stderr)
        return INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
