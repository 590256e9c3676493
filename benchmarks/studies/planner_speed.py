"""The planner and the path sampler's check, compiled against their numpy references, in one run:
seconds per surrogate call and per planned path, the chosen z of both, and the check of raw
candidates (verdicts and seconds).

Run: ``python -m ikgym.benchmarks.studies.planner_speed --out FILE [--paths 4] [--folder F]
[--run BENCH_FOLDER]`` (the first ``--paths`` paths of each robot's model test set in
``--folder``; ``--run``: where a finished ``ikgym bench --heldout`` run spent its time; the load
average is recorded, and the file carries its provenance).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from ...fitting.files import write_atomic
from ...robots import make_robot
from ..paths.chart import chart
from ..paths.closed import FAMILIES, PathSampler, follow
from ..paths.planner import plan, surrogate
from ..provenance import provenance
from ..rl.generalize import FIT_TOL
from ..rl.heldout import BASELINES, test_set_for

ENGINES = ("numpy", "numba")


def best_of(f, repeats: int) -> float:
    """The least wall time of ``repeats`` calls of f (the least is the least disturbed)."""
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def measure(robot: str, count: int, folder: Path, candidates: int = 64) -> dict:
    r = make_robot(robot)
    ritz = BASELINES["ej-ritz"].ritz_map(r, FIT_TOL)
    assert ritz is not None  # ej-ritz is a Ritz map
    ch = chart(robot, ritz)
    paths = test_set_for(folder, robot, 64)[0][:count]
    z = np.vstack([np.zeros(ch.k), 2 * np.random.default_rng(0).random((2 * ch.k, ch.k)) - 1])
    out: dict = {"chart_dimensions": ch.k, "paths": count}
    for engine in ENGINES:  # one surrogate call of the planner's gradient batch (2 k + 1)
        f = [surrogate(r, ch, p, 0.05, engine=engine) for p in paths]
        f[0](z)  # loads (or compiles) the kernel outside the timing
        out[f"surrogate_call_seconds_{engine}"] = float(np.median(
            [best_of(lambda g=g: g(z), 5) for g in f]))
    plans = {e: [plan(r, ch, p, measure=False, engine=e) for p in paths] for e in ENGINES}
    for e in ENGINES:
        out[f"plan_seconds_{e}"] = [round(p.seconds, 4) for p in plans[e]]
        out[f"evaluations_{e}"] = [p.evaluations for p in plans[e]]
    out["max_abs_z_difference"] = float(max(np.max(np.abs(a.z - b.z))
                                            for a, b in zip(*plans.values(), strict=True)))
    out["max_rel_surrogate_difference"] = float(max(
        abs(a.surrogate - b.surrogate) / abs(b.surrogate)
        for a, b in zip(*plans.values(), strict=True)))
    t = time.perf_counter()
    measured = [plan(r, ch, p) for p in paths]
    out["plan_with_env_seconds_numba"] = round((time.perf_counter() - t) / count, 4)
    out["plan_with_env_leakage"] = [p.leakage for p in measured]
    sampler = PathSampler(r, spread=0.9, families=FAMILIES)
    cands = sampler.candidates(np.random.default_rng(7), candidates)
    checked = {}
    for e in ENGINES:
        follow(r, None, cands[:2], sampler.limits, engine=e)  # the kernel loaded
        t = time.perf_counter()
        checked[e] = follow(r, None, cands, sampler.limits, engine=e)
        out[f"check_seconds_per_path_{e}"] = (time.perf_counter() - t) / len(cands)
        # what a PathCycleEnv reset asks: one batch of the sampler's 16 candidates
        out[f"check_16_seconds_{e}"] = best_of(
            lambda e=e: follow(r, None, cands[:16], sampler.limits, engine=e), 3)
    out["check_candidates"] = len(cands)
    out["check_kept"] = int(checked["numba"].ok.sum())
    out["check_same_reasons"] = checked["numba"].reason == checked["numpy"].reason
    ok = checked["numpy"].ok
    out["check_max_abs_q_difference"] = float(np.max(np.abs(checked["numba"].q[ok]
                                                            - checked["numpy"].q[ok]),
                                                     initial=0.0))
    return out


def split(run: Path) -> dict:
    """Where a finished ``ikgym bench --heldout`` run (its folder) spent its time: the bench's
    wall seconds and scenario seconds, and per robot the held-out wall seconds, the labels and
    the summed unit seconds of the blends, the planner (its optimiser apart) and the rest."""
    bench = json.loads((run / "leaderboard.json").read_text())["meta"]
    held = json.loads((run / "heldout.json").read_text())
    out: dict = {"bench_seconds": bench["seconds"], "scenario_seconds": bench["scenario_seconds"],
                 "workers": bench["workers"]}
    for robot, data in held.items():
        if not isinstance(data, dict) or "sets" not in data:
            continue
        units = {"blends": 0.0, "planner_env": 0.0, "planner_optimiser": 0.0, "other": 0.0}
        for results in data["sets"].values():
            for method, rows in results["per_path"].items():
                seconds = sum(u.get("seconds") or 0.0 for u in rows)
                if method.startswith("blend"):
                    units["blends"] += seconds
                elif method == "planner":
                    units["planner_env"] += seconds
                    units["planner_optimiser"] += sum(u["planner_seconds"] for u in rows)
                else:
                    units["other"] += seconds
        out[robot] = {"heldout_seconds": data["meta"]["seconds"],
                      "label_seconds": data["meta"]["label_paths"]["seconds"],
                      "unit_seconds": {k: round(v, 1) for k, v in units.items()}}
    return out


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="the JSON file to write")
    parser.add_argument("--paths", type=int, default=4, help="test paths planned per robot")
    parser.add_argument("--folder", default="docs/results", help="where the test sets are")
    parser.add_argument("--robots", default="planar3r,puma560", help="comma-separated robots")
    parser.add_argument("--run", help="a finished `ikgym bench --heldout` folder: record where "
                        "its time went")
    args = parser.parse_args(argv)
    if not 1 <= args.paths <= 64:
        raise SystemExit("need 1 <= --paths <= 64")
    t0 = time.perf_counter()
    result: dict = {"load_average_before": os.getloadavg()}
    for robot in args.robots.split(","):
        result[robot] = measure(robot, args.paths, Path(args.folder))
        print(robot, json.dumps(result[robot]), flush=True)
    if args.run:
        result["bench_run"] = split(Path(args.run))
    result["load_average_after"] = os.getloadavg()
    result["provenance"] = provenance(
        "python -m ikgym.benchmarks.studies.planner_speed " + " ".join(
            sys.argv[1:] if argv is None else argv), time.perf_counter() - t0)
    write_atomic(Path(args.out), json.dumps(result, indent=1) + "\n")
    return result


if __name__ == "__main__":
    main()
