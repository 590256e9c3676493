"""Re-score what the published held-out study derives from the planner, with the current planner.

``python -m ikgym.benchmarks.studies.heldout_planner --out FOLDER [--robots planar3r,puma560]``
reads the published ``heldout.json`` and its test sets (``--against``, default
``docs/results``), runs ``ikgym heldout``'s own scoring (:func:`~..rl.heldout.score` with the
methods ``planner`` and the amortised models, no agents) on the same test paths, and writes to
``FOLDER/heldout.json`` the published file in which only what depends on the planner is
replaced:

* the planner's units on both test sets and its costs (compute, the spread of its restarts);
* its labels of the training paths, and the amortised models trained on them
  (:data:`~..paths.amortized.LABELLED`: their units and costs); ``amortized-grad`` uses no
  label and stays as published;
* the figures of every row that read them: the rows of those methods, and in every other row
  ``planner_fraction``, ``gain_median``, ``vs_best_amortized`` and ``pareto``.

Every other unit and figure stays as published: the rows are recomputed by
:func:`~..rl.heldout.summarise` from the merged units, and the script refuses to write if any
other figure of any other row differs from the published one. ``meta["rescored"]`` records
what was replaced, the command, the commit, the units computed and the wall time. Publish the
folder with :mod:`.publish` (``--run FOLDER``).
"""

from __future__ import annotations

import argparse
import copy
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from ...fitting.files import write_atomic
from ..paths.amortized import LABELLED
from ..protocol import statistics
from ..provenance import command_line, commit
from ..rl import heldout as H

#: the row figures that read the planner's units or the best amortised model's
PLANNER_FIGURES = ("planner_fraction", "gain_median", "vs_best_amortized", "pareto")
PUBLISHED = Path(__file__).resolve().parents[2] / "docs" / "results"


def replaced_methods(data: dict) -> list[str]:
    return ["planner", *(f"amortized-{m}" for m in LABELLED
                         if f"amortized-{m}" in data["per_path"])]


def merge(published: dict, fresh: dict) -> tuple[dict, list[str]]:
    """``published``'s entry of one robot with the planner-derived units, costs and labels of
    ``fresh`` (a :func:`~..rl.heldout.score` entry on the same test sets) and its rows
    recomputed; ValueError if a figure that does not read the planner moved."""
    out = copy.deepcopy(published)
    robot = out["meta"]["robot"]
    names: list[str] = []
    for set_name, data in out["sets"].items():
        new = fresh["sets"][set_name]
        if new["test_set_sha256"] != data["test_set_sha256"]:
            raise ValueError(f"{set_name}: the re-scoring ran another test set")
        names = replaced_methods(data)
        for name in names:
            data["per_path"][name] = new["per_path"][name]
            data["costs"][name] = new["costs"][name]
        rows = H.summarise(data["per_path"], H.methods_of(data),
                           statistics.path_replicates(data["paths"]),
                           H.GUARD_MARGIN[robot], H.BEST_AMORTIZED[robot])
        rows = json.loads(json.dumps(rows))
        old = {r["method"]: r for r in data["rows"]}
        if [r["method"] for r in rows] != list(old):
            raise ValueError(f"{set_name}: the recomputed rows are not the published rows")
        for r in rows:
            if r["method"].split("+")[0] in names:
                continue
            moved = [c for c in set(r) | set(old[r["method"]]) if c not in PLANNER_FIGURES
                     and r.get(c) != old[r["method"]].get(c)]
            if moved:
                raise ValueError(f"{set_name}: {r['method']}'s {', '.join(sorted(moved))} "
                                 f"moved, but does not read the planner")
        data["rows"] = rows
    out["labels"] = fresh["labels"]
    out["meta"]["label_paths"] = fresh["meta"]["label_paths"]
    out["meta"]["planner"] = fresh["meta"]["planner"]
    return out, names


def _ritz_check(published: dict, fresh: dict) -> float:
    """The largest relative leakage difference of the ej-ritz units the re-scoring computed
    (its cache keys hash the map's bits, which this machine's fit may round otherwise) against
    the published ones: what the kept units would move by if they were computed here."""
    worst = 0.0
    for set_name, data in fresh["sets"].items():
        mine = published["sets"][set_name]["per_path"]["ej-ritz"]
        worst = max(worst, float(np.max(H.leakage_differences(data["per_path"]["ej-ritz"],
                                                              mine))))
    return worst


def rescore(robot: str, results: dict, against: Path, workers: int, progress: bool,
            command: str) -> dict:
    """The merged entry of ``robot`` (:func:`merge`), with ``meta["rescored"]``."""
    t0 = time.perf_counter()
    published = results[robot]
    amortized = [f"amortized-{m}" for m in LABELLED]
    with tempfile.TemporaryDirectory() as no_agents:
        _, meta, fresh = H.score(robot, no_agents, against, published["meta"]["paths"],
                                 published["meta"]["cycles"], workers=workers,
                                 methods=["planner", *amortized], progress=progress,
                                 results=copy.deepcopy(results), skipped={})
    merged, names = merge(published, fresh[robot])
    merged["meta"]["rescored"] = {
        "methods": names, "labels": True, "command": command, "commit": commit(),
        "units_computed": meta["units_computed"], "workers": meta["workers"],
        "seconds": round(time.perf_counter() - t0, 2),
        "ej_ritz_recomputed_max_relative_difference": _ritz_check(published, fresh[robot])}
    return merged


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True, help="folder to write heldout.json to")
    p.add_argument("--against", default=str(PUBLISHED),
                   help="folder of the published heldout.json and test sets")
    p.add_argument("--robots", default="planar3r,puma560,panda",
                   help="comma-separated robots of heldout.json to re-score")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    command = command_line("ikgym.benchmarks.studies.heldout_planner", argv)
    against = Path(args.against)
    results = json.loads((against / "heldout.json").read_text())
    if results.get("schema") != H.PROTOCOL:
        p.error(f"{against / 'heldout.json'} is not of schema {H.PROTOCOL}")
    robots = [r for r in args.robots.split(",") if r]
    unknown = [r for r in robots if r not in results or r == "schema"]
    if unknown:
        p.error(f"no published results for {', '.join(unknown)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    merged = dict(results)
    for robot in robots:
        merged[robot] = rescore(robot, results, against, args.workers, not args.no_progress,
                                command)
        info = merged[robot]["meta"]["rescored"]
        print(f"{robot}: {', '.join(info['methods'])} re-scored ({info['units_computed']} "
              f"units, {info['seconds']} s)", flush=True)
        write_atomic(out / "heldout.json", json.dumps(merged, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
