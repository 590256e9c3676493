"""How a fresh held-out run of the current code compares with the published study.

The published units (``docs/results/heldout.json``) stay valid while their cache keys (the
method specs) stay the same, so a run that reuses them reproduces the file; a cold run computes
every unit again on today's engine. This study compares a cold run's ``heldout.json`` with the
published one, method by method and unit by unit (the same test paths: their files' SHA-256
must agree): how many units have the same mean leakage to 1e-9, the largest relative
difference, and each side's mean leakage, median and failure rate.

Run: ``python -m ikgym.benchmarks.studies.heldout_reproduce --run FOLDER --out FILE``
(``--against`` another run's ``heldout.json``: two cold runs of one commit, say).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ...fitting.files import write_atomic
from ..provenance import command_line, provenance
from ..rl.heldout import leakage_differences

PUBLISHED = Path(__file__).resolve().parents[2] / "docs" / "results" / "heldout.json"
#: two units agree when their mean leakage differs by at most this, relative
AGREE = 1e-9


def _summary(units: list[dict]) -> dict:
    leak = np.array([u["leakage"] for u in units], dtype=float)
    return {"mean": float(np.mean(leak)), "median": float(np.median(leak)),
            "singular": int(sum(bool(u["singular"]) for u in units))}


def compare(published: dict, fresh: dict) -> dict:
    """Per robot, set and method present in both: the units' agreement and both summaries."""
    out: dict = {}
    for robot, mine in fresh.items():
        if not isinstance(mine, dict) or robot not in published:
            continue
        for name, data in mine["sets"].items():
            theirs = published[robot]["sets"].get(name)
            if theirs is None:
                continue
            if theirs["test_set_sha256"] != data["test_set_sha256"]:
                raise ValueError(f"{robot} {name}: the two runs scored different test sets")
            rows = out.setdefault(robot, {}).setdefault(name, {})
            for method, units in data["per_path"].items():
                old = theirs["per_path"].get(method)
                if not old or len(old) != len(units):
                    continue
                rel = leakage_differences(units, old)
                rows[method] = {"units": len(units), "agree": int(np.sum(rel <= AGREE)),
                                "max_relative_difference": float(np.max(rel)),
                                "published": _summary(old), "fresh": _summary(units)}
    return out


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", required=True, help="folder of a cold held-out run")
    parser.add_argument("--against", default=str(PUBLISHED),
                        help="the heldout.json to compare with (default: the published one)")
    parser.add_argument("--out", required=True, help="the JSON file to write")
    args = parser.parse_args(argv)
    fresh = json.loads((Path(args.run) / "heldout.json").read_text())
    robots = compare(json.loads(Path(args.against).read_text()), fresh)
    result: dict = {"agree_relative": AGREE, "robots": robots,
                    "fresh_seconds": {r: d["meta"].get("seconds") for r, d in fresh.items()
                                      if isinstance(d, dict) and "meta" in d}}
    command = command_line("ikgym.benchmarks.studies.heldout_reproduce", argv)
    result["provenance"] = provenance(command)
    write_atomic(Path(args.out), json.dumps(result, indent=1) + "\n")
    for robot, sets in robots.items():
        for name, rows in sets.items():
            for method, r in rows.items():
                print(f"{robot} {name} {method}: {r['agree']}/{r['units']} agree; mean "
                      f"{r['published']['mean']:.4g} -> {r['fresh']['mean']:.4g}")
    return result


if __name__ == "__main__":
    main()
