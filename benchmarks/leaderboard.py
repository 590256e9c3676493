"""Leaderboard rows, the Pareto front of leakage vs drift, and the md/csv/json files."""

from __future__ import annotations

import csv
import io
import json
import math

from ..fitting.files import write_atomic

#: the columns every row carries, in table order
COLUMNS = ("robot", "method", "mode", "final_error", "time_to_1e-3", "leakage_mean",
           "leakage_max", "repeatability_drift_1", "repeatability_drift_K", "gravity_drift",
           "gravity_drift_pymunk", "pareto", "seconds")

RANKING = (
    "Ranking: leakage (the paper's delta, mean along the IK run) and repeatability (joint-space "
    "drift after K closed cycles) pull in opposite directions, so neither alone ranks. Rows are "
    "sorted by Pareto front on (leakage_mean, repeatability_drift_K), both lower-is-better, then "
    "by leakage_mean; `*` marks the methods no other method beats on both (front 1). Drifts below "
    "1e-6 rad count as equal (integration noise)."
)

NOISE = 1e-6  # rad: RK4 at dt = 0.05 s closes loops to ~1e-8; below this drifts tie


def _key(row, name):
    v = row.get(name)
    return math.inf if v is None else max(float(v), NOISE if "drift" in name else 0.0)


def pareto_fronts(rows: list[dict], objectives=("leakage_mean", "repeatability_drift_K")):
    """Front index (1 = non-dominated) of each row, within its robot."""
    fronts = {}
    for robot in {r["robot"] for r in rows}:
        group = [r for r in rows if r["robot"] == robot]
        remaining, k = list(group), 1
        while remaining:
            front = [r for r in remaining if not any(
                all(_key(o, m) <= _key(r, m) for m in objectives)
                and any(_key(o, m) < _key(r, m) for m in objectives)
                for o in remaining if o is not r)]
            for r in front:
                fronts[id(r)] = k
            remaining = [r for r in remaining if id(r) not in fronts]
            k += 1
    return [fronts[id(r)] for r in rows]


def rank(rows: list[dict]) -> list[dict]:
    for row, front in zip(rows, pareto_fronts(rows), strict=True):
        row["pareto_front"] = front
        row["pareto"] = front == 1
    return sorted(rows, key=lambda r: (r["robot"], r["pareto_front"], _key(r, "leakage_mean")))


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "*" if v else ""
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.2e}"
    return str(v)


def markdown(rows: list[dict], meta: dict) -> str:
    out = ["# ikgym leaderboard", "",
           f"ikgym {meta['version']}, seed {meta['seed']}, K = {meta['cycles']} cycles, "
           f"{'quick' if meta['quick'] else 'full'} run, {meta['seconds']:.1f} s.", "",
           RANKING, ""]
    for robot in dict.fromkeys(r["robot"] for r in rows):
        out += [f"## {robot}", "", "| " + " | ".join(COLUMNS[1:]) + " |",
                "|" + "---|" * (len(COLUMNS) - 1)]
        for r in rows:
            if r["robot"] == robot:
                out.append("| " + " | ".join(_fmt(r.get(c)) for c in COLUMNS[1:]) + " |")
        out.append("")
    return "\n".join(out)


def to_csv(rows: list[dict]) -> str:
    keys = list(COLUMNS) + sorted({k for r in rows for k in r} - set(COLUMNS))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def write(out_dir, rows: list[dict], meta: dict) -> None:
    """leaderboard.md, .csv and .json, each written atomically."""
    write_atomic(out_dir / "leaderboard.json",
                 json.dumps({"meta": meta, "ranking": RANKING, "rows": rows}, indent=2) + "\n")
    write_atomic(out_dir / "leaderboard.csv", to_csv(rows))
    write_atomic(out_dir / "leaderboard.md", markdown(rows, meta) + "\n")
