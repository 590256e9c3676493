"""The held-out study under model mismatch: every method plans, is fitted and is trained with the
nominal model, and the env runs a plant whose dynamics differ from it.

``python -m ikgym.benchmarks.studies.mismatch --out FOLDER [--robots planar3r,puma560]`` scores
every held-out method with ``ikgym heldout``'s own scoring (:func:`~..rl.heldout.score` with
``plant="<robot>-mismatch"``, :mod:`ikgym.robots.mismatch`: other link masses and inertias and a
payload at the hand, the same kinematics) on both published test sets (``--against``, default
``docs/results``) and writes ``FOLDER/heldout-mismatch.json`` in ``heldout.json``'s schema, each
robot's ``meta.plant`` naming the plant. The kinematics are the model's, so every extended-
Jacobian method moves the joints exactly as on the model: its closures and failures are the
model's, and its leakage is the plant's. The inverses that read the inertia (``dc``, the
blends) read the plant's. No agent is scored here: :mod:`.rl_budget` ``--plant`` scores them
against this file. Publish the folder's file with :mod:`.publish` (``--file``).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from ...fitting.files import write_atomic
from ..provenance import command_line, commit
from ..rl import heldout as H

PUBLISHED = Path(__file__).resolve().parents[2] / "docs" / "results"
ROBOTS = ("planar3r", "puma560")


def plant_of(robot: str) -> str:
    return f"{robot}-mismatch"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True, help="folder to write heldout-mismatch.json to")
    p.add_argument("--against", default=str(PUBLISHED),
                   help="folder of the published test sets")
    p.add_argument("--robots", default=",".join(ROBOTS))
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    robots = [r for r in args.robots.split(",") if r]
    if any(r not in ROBOTS for r in robots):
        p.error(f"the mismatch study runs on {', '.join(ROBOTS)}")
    against, out = Path(args.against), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    command = command_line("ikgym.benchmarks.studies.mismatch", argv)
    made = commit()
    results: dict = {"schema": H.PROTOCOL}
    for robot in robots:
        sets = {name: against / f"heldout_paths_{robot}{'' if name == 'model' else '_' + name}"
                                f".json" for name in ("model", "shifted")}
        with tempfile.TemporaryDirectory() as no_agents:
            _, meta, scored = H.score(robot, no_agents, out, workers=args.workers,
                                      progress=not args.no_progress, results={}, skipped={},
                                      sets=sets, plant=plant_of(robot))
        results[robot] = scored[robot]
        results[robot]["meta"].update(command=command, commit=made)
        for s in results[robot]["sets"].values():
            s["test_set"] = Path(s["test_set"]).name
        results[robot]["meta"]["test_set"] = Path(meta["test_set"]).name
        write_atomic(out / "heldout-mismatch.json", json.dumps(results, indent=1) + "\n")
        print(f"{robot}: scored on {plant_of(robot)} in {meta['seconds']} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
