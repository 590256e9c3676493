"""The held-out study's tuned choices, made on validation paths: the guard's margin and the
amortised model the rows are compared with.

``python -m ikgym.benchmarks.studies.validation --out FOLDER [--robots planar3r,puma560,panda]
[--paths 64]`` draws each robot's validation paths (the training distribution,
:data:`~..paths.closed.VALIDATION_SEED`, never a test path), scores every held-out method on
them with ``ikgym heldout``'s own scoring (:func:`~..rl.heldout.score`, no agents: their
weights are not in the checkout) and writes ``FOLDER/validation.json``:

* ``margin``: for each candidate of :data:`MARGINS`, every method's guarded rows on the
  validation paths; the chosen margin has the fewest guarded failures summed over the methods
  the guard decides for (every method but the fallbacks, :data:`~..rl.heldout.FALLBACKS`),
  then the lowest median leakage, then the smallest margin (the guard steps in least);
* ``best_amortized``: the amortised model under the guard (as it would be deployed) with the
  lowest failure rate, then the lowest median leakage, at the chosen margin: the row every
  other is compared with.

``tests/test_validation_choices.py`` holds :data:`~..rl.heldout.GUARD_MARGIN` and
:data:`~..rl.heldout.BEST_AMORTIZED` to the published file. Publish the folder with
:mod:`.publish` (``--file``).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from ...fitting.files import write_atomic
from ...robots import make_robot, positive_int
from ..paths.amortized import MODELS
from ..paths.batch import fitting_box
from ..paths.closed import VALIDATION_SEED, PathSampler, save_paths
from ..protocol import statistics
from ..provenance import command_line, commit
from ..rl import heldout as H

#: the guard margins tried (the extended margin is scale-invariant, in [0, 1])
MARGINS = (0.0, 0.005, 0.01, 0.02, 0.03, 0.05, 0.1)
#: most validation paths one run may ask for
MAX_PATHS = 512


def validation_paths(robot: str, count: int, folder: Path) -> Path:
    """``folder/validation_paths_<robot>.json``: ``count`` paths of the training distribution
    drawn from :data:`~..paths.closed.VALIDATION_SEED`."""
    paths = PathSampler(make_robot(robot), region=fitting_box(robot)).sample(
        np.random.default_rng(VALIDATION_SEED), count)
    return save_paths(folder / f"validation_paths_{robot}.json", robot, paths, VALIDATION_SEED)


def guarded_methods(rows: list[dict]) -> list[str]:
    """The methods the guard decides for: every unguarded row but the fallbacks'."""
    return [r["method"] for r in rows
            if not r["method"].endswith("+guard") and r["method"] not in H.FALLBACKS]


def margin_table(data: dict, margins=MARGINS) -> list[dict]:
    """Per margin: the guarded failures summed over :func:`guarded_methods`, their median
    leakage (the median over methods of each method's median) and the fallback rate."""
    index = statistics.path_replicates(data["paths"])
    methods = H.methods_of(data)
    out = []
    for m in margins:
        rows = {r["method"]: r for r in H.summarise(data["per_path"], methods, index, m)}
        chosen = [rows[name + "+guard"] for name in guarded_methods(data["rows"])]
        medians = [r["leakage_median"] for r in chosen]
        out.append({
            "margin": m, "methods": len(chosen),
            "failures": int(round(sum(r["failure_rate"] * data["paths"] * (r["seeds"] or 1)
                                      for r in chosen))),
            "leakage_median": H.finite_or_none(np.median([np.inf if v is None else v
                                                          for v in medians])),
            "fell_back": float(np.mean([r["fell_back"] for r in chosen]))})
    return out


def choose_margin(table: list[dict]) -> float:
    """The fewest failures, then the lowest median leakage (none: every run stopped), then the
    smallest margin."""
    return min(table, key=lambda r: (r["failures"], np.inf if r["leakage_median"] is None
                                     else r["leakage_median"], r["margin"]))["margin"]


def best_amortized(rows: list[dict]) -> str:
    """The guarded amortised model of the lowest failure rate, then the lowest median
    leakage."""
    models = [r for r in rows if r["method"] in {f"amortized-{m}+guard" for m in MODELS}]
    return min(models, key=lambda r: (r["failure_rate"], np.inf if r["leakage_median"] is None
                                      else r["leakage_median"]))["method"]


def study(robot: str, count: int, folder: Path, workers: int, progress: bool) -> dict:
    t0 = time.perf_counter()
    file = validation_paths(robot, count, folder)
    with tempfile.TemporaryDirectory() as no_agents:
        _, meta, results = H.score(robot, no_agents, folder, count, workers=workers,
                                   progress=progress, results={}, skipped={},
                                   sets={"validation": file})
    data = results[robot]["sets"]["validation"]
    table = margin_table(data)
    margin = choose_margin(table)
    rows = [{k: r.get(k) for k in ("method", "failure_rate", "leakage_median",
                                    "leakage_closed", "fell_back")}
            for r in H.summarise(data["per_path"], H.methods_of(data),
                                 statistics.path_replicates(count), margin)]
    return {"paths": count, "seed": VALIDATION_SEED, "paths_file": file.name,
            "paths_sha256": data["test_set_sha256"], "margins": table,
            "margin": margin, "best_amortized": best_amortized(rows), "rows": rows,
            "units_computed": meta["units_computed"], "workers": meta["workers"],
            "seconds": round(time.perf_counter() - t0, 2)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True, help="folder to write validation.json to")
    p.add_argument("--robots", default=",".join(H.ROBOTS),
                   help="comma-separated robots (default: %(default)s)")
    p.add_argument("--paths", type=int, default=64, help="validation paths a robot")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    count = positive_int(args.paths, "paths", maximum=MAX_PATHS)
    robots = [r for r in args.robots.split(",") if r]
    unknown = [r for r in robots if r not in H.ROBOTS]
    if unknown:
        p.error(f"validation paths exist for {', '.join(H.ROBOTS)}, not {', '.join(unknown)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    command = command_line("ikgym.benchmarks.studies.validation", argv)
    result: dict = {"command": command, "commit": commit(), "margins": list(MARGINS),
                    "fallbacks": list(H.FALLBACKS)}
    for robot in robots:
        result[robot] = study(robot, count, out, args.workers, not args.no_progress)
        r = result[robot]
        print(f"{robot}: margin {r['margin']}, best amortised {r['best_amortized']} "
              f"({r['seconds']} s)", flush=True)
        write_atomic(out / "validation.json", json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
