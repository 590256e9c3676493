"""How far a leaderboard's figures moved between two runs (a re-baseline).

Run: ``python -m ikgym.benchmarks.studies.rebaseline OLD.json NEW.json [...] --out FILE``
(pairs of leaderboard-<robot>.json files). Per pair: the numeric figures both rows carry
(matched by robot and method; not the seconds or the Pareto ranks), how many differ, the
largest relative change among those that moved by at most ``--small`` (relative to
max(|old|, 1e-20): the DC inverse's exact zero leakage prints as ~1e-31 of rounding) and the
figures that moved more (method, figure, old, new), and the rows or figures only one file has.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from ...fitting.files import write_atomic


def _numbers(row: dict) -> dict[str, float]:
    return {k: float(v) for k, v in row.items()
            if isinstance(v, (int, float)) and not isinstance(v, bool)
            and k not in ("seconds", "pareto_front")
            and not k.startswith("heldout_") and k != "planner_fraction"
            and math.isfinite(float(v))}


def compare(old: dict, new: dict, small: float = 1e-6, zero: float = 1e-20) -> dict:
    before = {(r["robot"], r["method"]): r for r in old["rows"] if r.get("mode") != "paths"}
    after = {(r["robot"], r["method"]): r for r in new["rows"] if r.get("mode") != "paths"}
    compared = moved = 0
    largest_small = 0.0
    large = []
    for key in sorted(before.keys() & after.keys()):
        a, b = _numbers(before[key]), _numbers(after[key])
        for name in sorted(a.keys() & b.keys()):
            compared += 1
            if a[name] == b[name]:
                continue
            moved += 1
            rel = abs(b[name] - a[name]) / max(abs(a[name]), zero)
            if rel <= small:
                largest_small = max(largest_small, rel)
            else:
                large.append({"method": key[1], "figure": name, "old": a[name], "new": b[name],
                              "relative": rel})
        for name in sorted(a.keys() ^ b.keys()):
            large.append({"method": key[1], "figure": name, "old": a.get(name),
                          "new": b.get(name), "relative": None})
    return {"compared": compared, "moved": moved, "small": small,
            "moved_small": moved - sum(x["relative"] is not None for x in large),
            "largest_small_relative": largest_small, "moved_more": large,
            "rows_only_old": sorted(m for _, m in before.keys() - after.keys()),
            "rows_only_new": sorted(m for _, m in after.keys() - before.keys())}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+", help="OLD NEW pairs of leaderboard JSON files")
    parser.add_argument("--out", required=True, help="the JSON file to write")
    parser.add_argument("--small", type=float, default=1e-6,
                        help="relative change counted as rounding (default 1e-6)")
    args = parser.parse_args(argv)
    if len(args.files) % 2:
        raise SystemExit("give the files as OLD NEW pairs")
    result = {}
    for old, new in zip(args.files[::2], args.files[1::2], strict=True):
        result[Path(new).name] = compare(json.loads(Path(old).read_text()),
                                         json.loads(Path(new).read_text()), args.small)
    write_atomic(Path(args.out), json.dumps(result, indent=1) + "\n")
    print(json.dumps({k: {x: v[x] for x in ("compared", "moved", "moved_small",
                                            "largest_small_relative")}
                      for k, v in result.items()}, indent=1))
    return result


if __name__ == "__main__":
    main()
