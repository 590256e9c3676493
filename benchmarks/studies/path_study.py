"""The path study: does learning beat fitting on closed paths it has not seen, at what cost?

``python -m ikgym.benchmarks.studies.path_study --seeds 0-4`` runs, in order:

1. ``train``: path agents of every kind (``--bases``: episode-mode residuals on the linear and
   polynomial(2) Ritz coefficients, the EJ/DC blend and the step-mode residual with its
   repeatability term), every algorithm x seed x robot, mapped over the executor
   (``results/paths/``; budgets from ``hyperparams/<algo>.yml`` unless ``--decisions``);
2. ``heldout``: every method on the held-out paths of each robot (``results/heldout.*``);
3. ``curves``: the learning-curve figures (``docs/path_learning_curves_<robot>.png``);
4. ``timing``: the same small bench sweep (``ikgym bench --quick``: both robots, the six
   deterministic baselines) on the local executor and on a local Ray instance, wall times (and
   Ray's start-up and shut-down alone) and whether the leaderboards agree.

Everything measured is written to ``results/path_study.json``.

``--steps`` picks a subset (e.g. ``--steps heldout,curves``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from ...fitting.files import output_folder, write_atomic
from ..executors import make_executor
from ..rl.commands import seeds as parse_seeds

STEPS = ("train", "heldout", "curves", "timing")
#: also available: ``tune`` (a short Optuna study of the SAC path agent on 2 workers)


def train_all(args) -> dict:
    from ..rl.generalize import train_path_agent

    folder = str(Path(args.out) / "paths")
    units = [(r, a, s, b, args.decisions, folder)
             for r in args.robots for b in args.bases for a in args.algos for s in args.seeds]
    t0 = time.perf_counter()
    with make_executor(args.executor, args.workers, args.address) as pool:
        cards = [c for c, _ in pool.map(train_path_agent, units)]
    return {"wall_s": round(time.perf_counter() - t0, 1), "agents": len(cards),
            "bases": args.bases, "decisions": {c["name"]: c["decisions"] for c in cards},
            "steps_per_second": {c["name"]: c["steps_per_second"] for c in cards},
            "seconds": {c["name"]: c["wall_time_s"] for c in cards}}


def heldout_all(args) -> dict:
    from ..rl.heldout import heldout

    out = {}
    for r in args.robots:
        rows, meta = heldout(r, Path(args.out) / "paths", args.out, args.paths, args.cycles,
                             args.executor, args.workers, args.address, progress=False)
        out[r] = {"seconds": meta["seconds"], "rows": len(rows)}
    return out


def curves_all(args) -> dict:
    from ..rl.curves import plot

    data = json.loads((Path(args.out) / "heldout.json").read_text())
    out = {}
    for r in args.robots:
        c = data.get(r, {}).get("meta", {}).get("distribution_fits", {}).get("ej-ritz-paths", {})
        out[r] = str(plot(r, Path(args.out) / "paths", Path(args.docs) /
                          f"path_learning_curves_{r}.png", c.get("c")))
    return out


def timing(args) -> dict:
    from ..bench import bench

    workers = args.workers or 2
    t0 = time.perf_counter()
    with make_executor("ray", workers):
        pass
    start_stop = round(time.perf_counter() - t0, 2)
    result: dict[str, float | bool | str] = {"ray_start_stop_s": start_stop}
    boards = {}
    none = output_folder(Path(args.out) / "timing-no-agents")  # the baselines only
    for kind in ("local", "ray"):
        t0 = time.perf_counter()
        rows, _ = bench("all", None, quick=True, out=Path(args.out) / f"timing-{kind}",
                        workers=workers, progress=False, agents_dir=none, executor=kind)
        result[kind + "_s"] = round(time.perf_counter() - t0, 2)
        boards[kind] = {(r["robot"], r["method"]): {k: v for k, v in r.items()
                                                    if k != "seconds"} for r in rows}
    result["identical"] = boards["local"] == boards["ray"]
    result["sweep"] = (f"ikgym bench --quick (both robots, the {len(rows) // 2} baselines, "
                       f"{workers} workers)")
    return result


def tune_short(args) -> dict:
    from ..rl.tune import tune

    out = Path(args.out) / "tune"
    output_folder(out)
    t0 = time.perf_counter()
    summary = tune(args.robots[0], "sac", n_trials=args.trials, study="study-sac",
                   storage=f"sqlite:///{out / 'study.db'}", workers=args.workers or 2,
                   executor=args.executor, address=args.address, decisions=args.decisions,
                   out=out)
    return {**summary, "wall_s": round(time.perf_counter() - t0, 1)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--robots", default="planar3r,puma560")
    p.add_argument("--algos", default="ppo,sac")
    p.add_argument("--seeds", default="0-4")
    p.add_argument("--bases", default="linear,polynomial,blend,step",
                   help="the path agents' kinds (ikgym train-paths --basis)")
    p.add_argument("--decisions", type=int, help="training budget of every agent (default: "
                   "n_timesteps of hyperparams/<algo>.yml)")
    p.add_argument("--paths", type=int, default=64)
    p.add_argument("--cycles", type=int, default=3)
    p.add_argument("--out", default="results")
    p.add_argument("--docs", default="docs")
    p.add_argument("--steps", default=",".join(STEPS))
    p.add_argument("--executor", default="local")
    p.add_argument("--address")
    p.add_argument("--workers", type=int)
    p.add_argument("--trials", type=int, default=6, help="Optuna trials of the tune step")
    args = p.parse_args(argv)
    args.robots, args.algos = args.robots.split(","), args.algos.split(",")
    args.seeds = parse_seeds(args.seeds)
    args.bases = args.bases.split(",")
    output_folder(args.out)
    summary_file = Path(args.out) / "path_study.json"
    summary = json.loads(summary_file.read_text()) if summary_file.exists() else {}
    for step in args.steps.split(","):
        fn = {"train": train_all, "heldout": heldout_all, "curves": curves_all,
              "timing": timing, "tune": tune_short}[step]
        t0 = time.perf_counter()
        key = step if step == "timing" else f"{step}:{','.join(args.robots)}"
        summary[key] = {**fn(args), "step_wall_s": round(time.perf_counter() - t0, 1)}
        write_atomic(summary_file, json.dumps(summary, indent=2) + "\n")
        print(key, json.dumps(summary[key])[:400], flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
