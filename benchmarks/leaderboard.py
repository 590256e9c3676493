"""Leaderboard rows, the Pareto front of leakage vs drift, and the md/csv/json files."""

from __future__ import annotations

import csv
import io
import json
import math
import statistics

from ..fitting.files import write_atomic

#: the columns every row carries, in table order
COLUMNS = ("robot", "method", "mode", "final_error", "time_to_1e-3", "leakage_mean",
           "leakage_max", "repeatability_drift_1", "repeatability_drift_K",
           "repeatability_drift_last", "repeatability_drift_rest", "hold_ee_displacement",
           "hold_ee_displacement_pymunk", "heldout_failure_rate", "heldout_leakage_median",
           "heldout_drift_K_median",
           "pareto", "seconds")
#: the held-out benchmark's scores (:mod:`ikgym.benchmarks.rl.heldout`), joined by method name
HELDOUT_COLUMNS = ("heldout_failure_rate", "heldout_leakage_median", "heldout_drift_K_median")
#: the held-out table of each robot
HELDOUT_TABLE = ("method", "mode", "seeds", "heldout_failure_rate", "heldout_leakage_median",
                 "heldout_vs_ritz", "heldout_leakage_closed", "heldout_drift_K_median",
                 "heldout_gain_median", "heldout_pareto")
#: the held-out row's figures the leaderboard row carries, as ``heldout_<figure>`` (an
#: interval as ``heldout_<figure it bounds>_ci95``)
HELDOUT_FIGURES = {"failure_rate": "failure_rate", "failure_ci95": "failure_rate_ci95",
                   "leakage_median": "leakage_median", "median_ci95": "leakage_median_ci95",
                   "vs_ritz": "vs_ritz", "leakage_closed": "leakage_closed",
                   "drift_K_median": "drift_K_median", "gain_median": "gain_median"}
HELDOUT = (
    "Held-out closed paths (`ikgym bench --heldout N`): every method on N closed task paths "
    "no method was fitted or trained on (filtered by model-level criteria only), K = {cycles} "
    "cycles each, each method unguarded and `+guard` (one protocol: a rehearsal cycle must "
    "close and keep clear of the extended singularity, else the first of ej-ritz, "
    "ej-ritz-poly2, ej-ritz-pinv, pinv whose own rehearsal passes runs). Primary endpoints: "
    "`heldout_failure_rate`, paths not closed to 1e-3 rad after K cycles or stopped; "
    "`heldout_leakage_median`, the median over the paths of the mean delta, a stopped run at "
    "+inf; `heldout_vs_ritz`, the median difference to ej-ritz with the paths where the row "
    "is lower : higher and the sign test's p-value. Secondary: `heldout_leakage_closed`, the "
    "mean over the runs that closed; `heldout_drift_K_median`, the median |q(K cycles) - "
    "q(0)|; `heldout_gain_median`, the per-path median of (L_ritz - L) / (L_ritz - "
    "L_planner). Mode `paths`: methods that exist only here (the planner, the fits over the "
    "training paths, the amortised models, constant EJ/DC blends, the path agents); "
    "`heldout_pareto` marks the rows no other beats on both failure rate and median leakage. "
    "Intervals and the other paired tests: heldout.json."
)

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


#: the figures averaged over an agent's seeds (aggregate rows)
AGGREGATED = ("final_error", "leakage_mean", "leakage_max", "cycle_leakage_mean",
              "repeatability_drift_1", "repeatability_drift_K", "hold_ee_displacement",
              "hold_ee_displacement_pymunk")
#: the columns of the agents' table, beside the Ritz baseline
AGENT_COLUMNS = ("method", "mode", "seeds", "leakage_mean", "cycle_leakage_mean",
                 "repeatability_drift_1", "repeatability_drift_K", "hold_ee_displacement",
                 "hold_ee_displacement_pymunk", "pareto")
AGGREGATION = (
    "Agents: each trained agent (one seed) is a row of the table above, ranked like every "
    "method. Below, the rows of one algorithm, mode and task are aggregated over their seeds: "
    "mean ± sample standard deviation, `pareto` counts the seeds on front 1; ej-ritz (the "
    "zero residual) for reference. `cycle_leakage_mean` is the mean leakage along the closed "
    "path of the cycle scenario, the path the agents train on."
)


def aggregate(rows: list[dict]) -> list[dict]:
    """One row per (robot, agent group): mean, std (ddof 1), min and max of :data:`AGGREGATED`
    over the seeds; ``failures`` counts seeds whose runs hit a singularity or diverged."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        if r.get("group"):
            groups.setdefault((r["robot"], r["group"]), []).append(r)
    out = []
    for (robot, group), rs in groups.items():
        k = len(rs)
        agg = {"robot": robot, "method": f"{group} ({k} seed{'s' if k > 1 else ''})",
               "group": group, "mode": rs[0].get("mode"), "seeds": k,
               "seed_list": sorted(r["seed"] for r in rs),
               "pareto": f"{sum(bool(r.get('pareto')) for r in rs)}/{k}",
               "failures": sum(any(key.endswith(("_singular", "_diverged")) for key in r)
                               for r in rs)}
        for name in AGGREGATED:
            vals = [float(r[name]) for r in rs if r.get(name) is not None]
            if vals:
                agg[name] = statistics.mean(vals)
                agg[f"{name}_std"] = statistics.stdev(vals) if len(vals) > 1 else 0.0
                agg[f"{name}_min"], agg[f"{name}_max"] = min(vals), max(vals)
        out.append(agg)
    return sorted(out, key=lambda a: (a["robot"], a["group"]))


def join_heldout(rows: list[dict], robot: str, heldout_rows: list[dict], meta: dict) -> list[dict]:
    """``rows`` with the held-out scores of ``robot`` (``heldout_rows``: rows of
    :func:`ikgym.benchmarks.rl.heldout.summarise`) joined by method name; the held-out methods
    that are no leaderboard row become rows of their own (mode ``paths``), after the others."""
    mine = {r["method"]: r for r in rows if r["robot"] == robot}
    extra = []
    for h in heldout_rows:
        row = mine.get(h["method"])
        if row is None:
            row = {"robot": robot, "method": h["method"], "mode": "paths", "pareto": None,
                   "pareto_front": None, "seeds": h.get("seeds")}
            extra.append(row)
        for c, name in HELDOUT_FIGURES.items():
            row[f"heldout_{name}"] = h.get(c)
        row["heldout_pareto"] = h.get("pareto") == "*" if h.get("pareto") != "-" else None
        row["heldout_paths"], row["heldout_cycles"] = meta["paths"], meta["cycles"]
    return rows + extra


#: characters that are text in Markdown only when escaped: GFM's cell separator, the inline
#: syntax (code, emphasis, strikethrough, links, MyST's dollar math) and raw HTML
_MARKDOWN = {**{c: "\\" + c for c in "\\|`*_~]$"}, "<": "&lt;", ">": "&gt;", "&": "&amp;"}


class Markdown(str):
    """Text already written as Markdown: :func:`fmt` puts it in a cell as it is."""


def md(text) -> str:
    """``text`` as Markdown inline text (a table cell, a heading, a list item) that renders as
    itself: the table stays a table and no markup or HTML comes through. Control characters
    and other non-printable code points (newlines, terminal escapes) are shown as their Python
    escapes (``\\n``, ``\\x1b``). Left as they are, so that plain names read the same: a ``*``
    or ``_`` between spaces, a ``_`` inside a word (neither can open or close emphasis) and a
    ``]`` not followed by ``(`` (no inline link without one).

    >>> print(md("x_y | <b>*\\n"))
    x_y \\| &lt;b&gt;\\*\\n
    """
    s, out = str(text), []
    for i, c in enumerate(s):
        # the neighbours as rendered: a non-printable one shows as its (non-space) escape
        before, after = s[i - 1] if i else " ", s[i + 1] if i + 1 < len(s) else " "
        if not c.isprintable():
            out.append(repr(c)[1:-1])
        elif (c in "*_" and before == after == " " or c == "]" and after != "("
              or c == "_" and before.isalnum() and after.isalnum()):
            out.append(c)
        else:
            out.append(_MARKDOWN.get(c, c))
    return "".join(out)


def code(text) -> Markdown:
    """``text`` as a code span, or as :func:`md` text when a code span would not show it as it
    is, in a table or outside one (backticks, backslashes, pipes, non-printable characters), or
    would hold a report marker (``<!--``), which the next ``ikgym report`` would read."""
    s = str(text)
    plain = s and s.isprintable() and s.strip() == s and not any(c in s for c in "`\\|<")
    return Markdown(f"`{s}`" if plain else md(s))


def fmt(v) -> str:
    """One table cell: ``-`` for a missing figure, ``*`` for true, numbers to 3 digits, an
    interval ``[lo, hi]``, a paired difference, anything else as :func:`md` text."""
    if v is None:
        return "-"
    if isinstance(v, Markdown):
        return v
    if isinstance(v, bool):
        return "*" if v else ""
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.2e}"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, dict) and isinstance(v.get("difference"), (int, float)) \
            and isinstance(v.get("p_bootstrap"), (int, float)):
        return f"{v['difference']:+.3g} (p {v['p_bootstrap']:.2g})"
    if isinstance(v, dict) and all(isinstance(v.get(k), int) for k in ("lower", "higher")):
        return paired_cell(v)
    if isinstance(v, list) and len(v) == 2 and not any(isinstance(x, (list, dict)) for x in v):
        return f"[{fmt(v[0])}, {fmt(v[1])}]"
    return md(v)


def paired_cell(test: dict) -> str:
    """A paired comparison of the primary endpoints (:func:`~.protocol.statistics.paired_paths`)
    in a cell: the median leakage difference, then the paths where the row is lower : higher
    and the sign test's p-value, e.g. ``-1.2 (40:12, p 1e-04)``."""
    d, p = test.get("median_difference"), test.get("p_sign")
    diff = "-" if not isinstance(d, (int, float)) else f"{d:+.3g}"
    sign = "-" if not isinstance(p, (int, float)) else f"{p:.2g}"
    return f"{diff} ({test['lower']}:{test['higher']}, p {sign})"


DIVERGED = ("`(div t)`: the hold run diverged (|q'| > max_speed) at t seconds; the figure is "
            "the largest displacement before that.")


def _decimal(v) -> str:
    """A number to one decimal (anything else as :func:`fmt` shows it)."""
    return f"{v:.1f}" if isinstance(v, (int, float)) and not isinstance(v, bool) else fmt(v)


def _cell(row, column) -> str:
    text = fmt(row.get(column))
    t = row.get(f"{column}_diverged_at")
    return text if t is None else f"{text} (div {_decimal(t)})"


def markdown(rows: list[dict], meta: dict) -> str:
    out = ["# ikgym leaderboard", "",
           f"ikgym {fmt(meta['version'])}, seed {fmt(meta['seed'])}, K = {fmt(meta['cycles'])} "
           f"cycles, {'quick' if meta['quick'] else 'full'} run, {_decimal(meta['seconds'])} s.",
           "", RANKING, ""]
    for robot in dict.fromkeys(r["robot"] for r in rows):
        held = any("heldout_failure_rate" in r for r in rows if r["robot"] == robot)
        cols = [c for c in COLUMNS[1:] if held or c not in HELDOUT_COLUMNS]
        out += [f"## {md(robot)}", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        for r in rows:
            if r["robot"] == robot and r.get("mode") != "paths":
                out.append("| " + " | ".join(_cell(r, c) for c in cols) + " |")
        out += ["", DIVERGED, ""]
        out += _agent_table(robot, rows)
        out += _heldout_table(robot, rows)
    skipped = meta.get("skipped_agents") or {}
    if skipped:
        out += ["## Skipped agents", ""]
        out += [f"- {code(folder)}: {md(reason)}" for folder, reason in skipped.items()] + [""]
    return "\n".join(out)


def _pm(row, name) -> str:
    if row.get(name) is None:
        return "-"
    std = row.get(f"{name}_std")
    return fmt(row[name]) if not std else f"{fmt(row[name])} ± {fmt(std)}"


def _agent_table(robot: str, rows: list[dict]) -> list[str]:
    aggs = [a for a in aggregate(rows) if a["robot"] == robot]
    if not aggs:
        return []
    out = [f"### {md(robot)}: agents over seeds", "", AGGREGATION, "",
           "| " + " | ".join(AGENT_COLUMNS) + " |", "|" + "---|" * len(AGENT_COLUMNS)]
    for r in [r for r in rows if r["robot"] == robot and r["method"] == "ej-ritz"] + aggs:
        cells = [fmt(r["method"]), fmt(r.get("mode")), fmt(r.get("seeds"))]
        cells += [_pm(r, c) for c in AGENT_COLUMNS[3:-1]]
        cells.append(fmt(r["pareto"]))
        out.append("| " + " | ".join(cells) + " |")
    failed = [f"{md(a['method'])}: {a['failures']}" for a in aggs if a["failures"]]
    if failed:
        out.append("")
        out.append("Seeds whose runs hit a singularity or diverged: " + ", ".join(failed) + ".")
    out.append("")
    return out


def _heldout_table(robot: str, rows: list[dict]) -> list[str]:
    mine = [r for r in rows if r["robot"] == robot and "heldout_failure_rate" in r]
    if not mine:
        return []
    out = [f"### {md(robot)}: held-out closed paths ({fmt(mine[0]['heldout_paths'])} paths)",
           "", HELDOUT.format(cycles=fmt(mine[0]["heldout_cycles"])), "",
           "| " + " | ".join(HELDOUT_TABLE) + " |", "|" + "---|" * len(HELDOUT_TABLE)]
    for r in mine:
        cells = []
        for c in HELDOUT_TABLE:
            name = c if c in r or c in ("method", "mode", "seeds") else f"heldout_{c}"
            text, ci = fmt(r.get(name)), r.get(f"{c}_ci95")
            cells.append(text if ci is None else f"{text} {fmt(ci)}")
        out.append("| " + " | ".join(cells) + " |")
    return out + [""]


def to_csv(rows: list[dict]) -> str:
    keys = list(COLUMNS) + sorted({k for r in rows for k in r} - set(COLUMNS))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def files(rows: list[dict], meta: dict) -> dict[str, str]:
    """leaderboard.json, .csv and .md by file name (nothing written)."""
    return {"leaderboard.json": json.dumps({"meta": meta, "ranking": RANKING, "rows": rows,
                                            "aggregation": AGGREGATION,
                                            "aggregates": aggregate(rows)}, indent=2) + "\n",
            "leaderboard.csv": to_csv(rows),
            "leaderboard.md": markdown(rows, meta) + "\n"}


def write(out_dir, rows: list[dict], meta: dict) -> None:
    """leaderboard.md, .csv and .json, each written atomically."""
    for name, text in files(rows, meta).items():
        write_atomic(out_dir / name, text)
