"""The amortised models against the number of planner labels they learn from.

``python -m ikgym.benchmarks.studies.label_sweep --out FOLDER [--robots planar3r,puma560]
[--labels 32,128,512,2048,4096]`` has the planner (:func:`~..rl.heldout.label_unit`, its
published budget) label the first N of the held-out study's training paths
(:data:`~..rl.heldout.LABEL_SEED`, the same sampler, extended to the largest N: the first 32
are the published labels' paths). Labels are kept in ``FOLDER/labels-<robot>.json`` as they
finish, so an interrupted run resumes. For each N every amortised model
(:data:`~..paths.amortized.MODELS`) is trained on the first N paths and scored on the published
model test set by ``ikgym heldout``'s own scoring (:func:`~..rl.heldout.score_rows`), and its
rows are summarised as the study's (:func:`~..rl.heldout.summarise`, the robot's guard margin
and the published units of the fallbacks and the planner). ``FOLDER/label-sweep.json`` holds
per robot and N each model's primary endpoints, unguarded and guarded, the label compute (the
planner's seconds, summed) and the training time; the planner's row is the reference.

``--plot FILE.json FIGURE.png [--rl RL.json]`` draws the published file against the compute
spent before the first test path (labels plus training): each model's median leakage under the
guard and its failure rate without it, the planner's as lines, and the RL groups of an
:mod:`.rl_budget` file as one line per algorithm and reward over its budgets, each point at a
seed's training time (the group's mean).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from ...fitting import AugmentingMap
from ...fitting.files import write_atomic
from ...robots import make_robot
from ..executors import make_executor
from ..paths.amortized import MODELS, amortize
from ..paths.batch import fitting_box
from ..paths.chart import ResidualChart
from ..paths.closed import PathSampler, load_paths
from ..pool import run_units
from ..protocol import statistics
from ..provenance import command_line, commit, machine
from ..rl import heldout as H

PUBLISHED = Path(__file__).resolve().parents[2] / "docs" / "results"
LABELS = (32, 128, 512, 2048, 4096)
#: most labels a robot (a label is a planner run, 0.3 s on the 3R)
MAX_LABELS = 16384
#: labels computed between two writes of the labels file
CHUNK = 128
#: the row figures kept per model
FIGURES = ("failure_rate", "failure_ci95", "leakage_median", "median_ci95", "leakage_closed",
           "vs_ritz", "fell_back")


def labels_for(robot: str, train: list, planner: H.HeldoutMethod, file: Path, runner,
               progress: bool) -> list[dict]:
    """The planner's label of every path of ``train``: read from ``file`` where it holds them
    (keyed by :func:`~..rl.heldout.unit_key`), else computed and added to it chunk by chunk."""
    assert planner.ritz is not None and planner.kappa is not None
    cache = json.loads(file.read_text()) if file.exists() else {}
    keys = [H.unit_key("label", robot, planner.spec(), p.to_dict(), 1) for p in train]
    todo = [i for i, k in enumerate(keys) if k not in cache]
    for start in range(0, len(todo), CHUNK):
        part = todo[start:start + CHUNK]
        done = run_units(runner, [(H.label_unit, (robot, planner.ritz, planner.kappa,
                                                  train[i].to_dict())) for i in part],
                         progress, f"labels {robot} {start + len(part)}/{len(todo)}")
        cache.update({keys[i]: u for i, u in zip(part, done, strict=True)})
        write_atomic(file, json.dumps(cache) + "\n")
    return [cache[k] for k in keys]


def sweep(robot: str, counts: list[int], folder: Path, against: Path, workers: int,
          progress: bool) -> dict:
    t0 = time.perf_counter()
    published = json.loads((against / "heldout.json").read_text())[robot]
    model_set = published["sets"]["model"]
    paths = load_paths(against / model_set["test_set"], robot)
    cycles = published["meta"]["cycles"]
    planner = H.planner_method(robot)
    assert planner.ritz is not None and planner.kappa is not None
    chart = ResidualChart(AugmentingMap.from_dict(planner.ritz), planner.kappa)
    r = make_robot(robot)
    train = PathSampler(r, region=fitting_box(robot)).sample(
        np.random.default_rng(H.LABEL_SEED), max(counts))
    kept = {n: model_set["per_path"][n] for n in (*H.FALLBACKS, "planner")}
    index = statistics.path_replicates(len(paths))
    out: dict = {"test_set_sha256": model_set["test_set_sha256"], "counts": counts, "rows": []}
    with make_executor("local", workers) as runner:
        labels = labels_for(robot, train, planner, folder / f"labels-{robot}.json", runner,
                            progress)
        Z = np.array([u["z"] for u in labels])
        seconds = np.cumsum([u["seconds"] for u in labels])
        for n in counts:
            am = amortize(r, chart, train[:n], Z[:n], paths)
            methods = [H.HeldoutMethod(f"amortized-{m}", "chart", ritz=planner.ritz,
                                       kappa=planner.kappa, z=tuple(map(tuple, v["z"])))
                       for m, v in am.items()]
            units = run_units(runner, [(H.score_rows, (robot, m, [p.to_dict() for p in paths],
                                                       cycles)) for m in methods],
                              progress, f"score {robot} {n} labels")
            per_path = {**kept, **{m.name: u for m, u in zip(methods, units, strict=True)}}
            rows = {row["method"]: row for row in H.summarise(
                per_path, [H.Named(k) for k in per_path], index, H.GUARD_MARGIN[robot])}
            for name, v in am.items():
                label_seconds = float(seconds[n - 1]) if v["uses_labels"] else 0.0
                for guarded in ("", "+guard"):
                    row = rows[f"amortized-{name}{guarded}"]
                    out["rows"].append({
                        "method": row["method"], "model": f"amortized-{name}",
                        "guarded": bool(guarded), "labels": n if v["uses_labels"] else 0,
                        "paths": n, "label_seconds": label_seconds,
                        "train_seconds": v["train_seconds"],
                        **{k: row.get(k) for k in FIGURES}})
            print(f"{robot}: {n} labels scored ({time.perf_counter() - t0:.0f} s)", flush=True)
    plan = {row["method"]: row for row in H.summarise(
        kept, [H.Named(k) for k in kept], index, H.GUARD_MARGIN[robot])}["planner"]
    out["planner"] = {"seconds_per_path": float(np.mean([u["planner_seconds"]
                                                         for u in kept["planner"]])),
                      **{k: plan.get(k) for k in FIGURES}}
    out["seconds"] = round(time.perf_counter() - t0, 2)
    return out


def rl_families(rl: dict | None, robot: str) -> dict[tuple[str, bool], list[dict]]:
    """The RL rows of an rl-budget.json by (algorithm and basis, with the reward it learned
    from; guarded), each family's rows in order of their budget: one line a family over its
    budgets."""
    out: dict[tuple[str, bool], list[dict]] = {}
    for row in (rl or {}).get(robot, {}).get("rows", []):
        base = row["method"].removesuffix("+guard")
        name, _, budget = base.partition("@")
        family = f"{name} (RL, {'test score' if budget.endswith('-metric') else 'return'})"
        out.setdefault((family, row["method"].endswith("+guard")), []).append(row)
    return {k: sorted(v, key=lambda row: row["decisions"]) for k, v in out.items()}


def plot(data: dict, figure: Path, rl: dict | None = None) -> Path:
    """The figure of the module docstring, from a label-sweep.json ``data`` and the RL groups
    of an rl-budget.json ``rl`` (:mod:`.rl_budget`) at a seed's training wall time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robots = [r for r in data if isinstance(data[r], dict) and "rows" in data[r]]
    fig, axes = plt.subplots(2, len(robots), figsize=(5.2 * len(robots), 7.2),
                             layout="constrained", squeeze=False)
    for j, robot in enumerate(robots):
        d = data[robot]
        top, bottom = axes[0, j], axes[1, j]
        for name in (f"amortized-{m}" for m in MODELS):
            for guarded, ax, key in ((True, top, "leakage_median"), (False, bottom,
                                                                     "failure_rate")):
                rows = [row for row in d["rows"] if row["model"] == name
                        and row["guarded"] is guarded]
                ax.plot([row["label_seconds"] + row["train_seconds"] for row in rows],
                        [np.nan if row[key] is None else row[key] for row in rows], "o-",
                        label=name)
        for ax, key in ((top, "leakage_median"), (bottom, "failure_rate")):
            ax.axhline(d["planner"][key], color="k", ls="--", label="planner (per path)")
        for (family, guarded), rows in rl_families(rl, robot).items():
            ax, key = (top, "leakage_median") if guarded else (bottom, "failure_rate")
            ax.plot([row["wall_time_s"] / row["seeds"] for row in rows],
                    [np.nan if row[key] is None else row[key] for row in rows],
                    "D--" if "test score" in family else "s-", label=family)
        top.set(xscale="log", yscale="log", title=robot,
                ylabel="median leakage, under the guard")
        bottom.set(xscale="log", xlabel="compute before the first test path [s]",
                   ylabel="failure rate, without the guard")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=3, fontsize=8)
    fig.suptitle("Held-out model set: learning against its compute")
    fig.savefig(figure, dpi=110)
    plt.close(fig)
    return figure


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", help="folder to write label-sweep.json and the labels to")
    p.add_argument("--against", default=str(PUBLISHED),
                   help="folder of the published heldout.json and test sets")
    p.add_argument("--robots", default="planar3r,puma560")
    p.add_argument("--labels", default=",".join(map(str, LABELS)),
                   help="label counts, comma-separated (default %(default)s)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--plot", nargs=2, metavar=("JSON", "PNG"),
                   help="draw a label-sweep.json instead of running")
    p.add_argument("--rl", metavar="JSON", help="with --plot: the RL groups of an "
                   "rl-budget.json (studies.rl_budget) as points")
    args = p.parse_args(argv)
    against = Path(args.against)
    if args.plot:
        plot(json.loads(Path(args.plot[0]).read_text()), Path(args.plot[1]),
             json.loads(Path(args.rl).read_text()) if args.rl else None)
        return 0
    if not args.out:
        p.error("--out is required to run the sweep")
    try:
        counts = sorted({int(c) for c in args.labels.split(",") if c})
    except ValueError:
        p.error(f"--labels takes comma-separated counts, not {args.labels!r}")
    if not counts or counts[0] < 1 or counts[-1] > MAX_LABELS:
        p.error(f"--labels takes counts from 1 to {MAX_LABELS}")
    robots = [r for r in args.robots.split(",") if r]
    if any(r not in ("planar3r", "puma560") for r in robots):
        p.error("the label sweep runs on planar3r and puma560")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    command = command_line("ikgym.benchmarks.studies.label_sweep", argv)
    result: dict = {"command": command, "commit": commit(), "machine": machine()}
    for robot in robots:
        result[robot] = sweep(robot, counts, out, against, args.workers, not args.no_progress)
        result["machine_end"] = machine()
        write_atomic(out / "label-sweep.json", json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
