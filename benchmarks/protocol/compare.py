"""A method's results beside every published row of the same suite and robot.

``paper-*`` suites: the leaderboard rows of ``leaderboard-<robot>.json`` (one run per scenario,
so a table, no test). ``heldout-*``: per test set, the primary endpoints of every published
method's per-path units (``heldout.json``) and paired per-path tests of the user's method
against each (on the same paths):

- failure: the paths where exactly one of the two fails, and the exact binomial (McNemar)
  p-value of that split;
- leakage: the sign test (exact binomial on the paths where one is lower; a stopped run counts
  at +inf), the Wilcoxon signed-rank p-value and a 95 % bootstrap interval of the median
  difference (user - published) over the paths where both completed.

A plot (PNG) shows the per-path leakage of every method, the user's first. Results of another
suite version than the published files' are refused.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ...fitting.files import parse_json, read_bounded
from ...robots.validation import printable
from . import statistics
from .endpoints import failed, median_leakage, path_summary
from .suites import get_suite

#: the plot's least leakage (the DC inverse's is rounding, ~1e-31)
PLOT_FLOOR = 1e-6
#: published files are read only up to this size
MAX_PUBLISHED = 1 << 28
#: the paper suite's published runs: K cycles and the quick flag they must have
FIGURES = ("final_error", "leakage_mean", "repeatability_drift_1", "repeatability_drift_K",
           "cycle_leakage_mean", "hold_ee_displacement", "hold_ee_displacement_pymunk")


def _read(path: Path, what: str) -> dict:
    if not path.is_file():
        raise ValueError(f"no published {what} at {printable(path)}; pass the folder of the "
                         f"published results (docs/results of a checkout) as published=")
    return parse_json(read_bounded(path, MAX_PUBLISHED, what), what)


def paired(mine: list[dict], theirs: list[dict]) -> dict:
    """The paired tests of the module docstring, ``mine`` against ``theirs`` path by path."""
    n = min(len(mine), len(theirs))
    return statistics.paired_paths(median_leakage(mine[:n]), [failed(u) for u in mine[:n]],
                                   median_leakage(theirs[:n]), [failed(u) for u in theirs[:n]])


def published_folder(published=None) -> Path:
    """``published``, or by default the checkout's docs/results (beside the installed source of
    an editable install), else ./docs/results."""
    if published is not None:
        return Path(published)
    beside = Path(__file__).resolve().parents[2] / "docs" / "results"
    return beside if beside.is_dir() else Path("docs/results")


def compare(results, published=None, plot=None) -> dict:
    """The comparison (module docstring): {"suite", "robot", "method", "rows"[, "sets"]} and,
    given ``plot`` (a path), the PNG written there. ``published``: the folder of the published
    results (default :func:`published_folder`)."""
    suite = get_suite(results.suite)
    folder = published_folder(published)
    if suite.kind == "scenarios":
        data = _read(folder / f"leaderboard-{results.robot}.json", "leaderboard")
        meta = data.get("meta", {})
        if (meta.get("cycles"), meta.get("quick")) != (suite.cycles, suite.quick):
            raise ValueError(f"the published leaderboard ran K = {meta.get('cycles')}, quick = "
                             f"{meta.get('quick')}: not {suite.id} (K = {suite.cycles}, quick = "
                             f"{suite.quick}); compare results of {suite.id} with a leaderboard"
                             f" of the same suite")
        mine = {"method": results.method, **results.summary}
        rows = [mine] + [r for r in data.get("rows", []) if isinstance(r, dict)
                         and any(r.get(k) is not None for k in FIGURES)]  # paper rows only
        return {"suite": suite.id, "robot": results.robot, "method": results.method,
                "rows": [{k: r.get(k) for k in ("method",) + FIGURES} for r in rows]}
    data = _read(folder / "heldout.json", "held-out results")
    sets = data.get(results.robot, {}).get("sets", {}) if isinstance(data, dict) else {}
    out: dict = {"suite": suite.id, "robot": results.robot, "method": results.method,
                 "sets": {}}
    for test_set in suite.sets:
        if test_set.name not in results.units:
            continue
        published_set = sets.get(test_set.name, {})
        if published_set.get("test_set_sha256") != test_set.sha256[results.robot]:
            raise ValueError(f"the published {test_set.name!r} set of {results.robot!r} is not "
                             f"{suite.id}'s (sha256 differs); compare with the results of the "
                             f"same suite version")
        mine = results.units[test_set.name]
        n = len(mine)
        rows = [{"method": results.method, **path_summary(mine)}]
        for name, units in published_set.get("per_path", {}).items():
            rows.append({"method": name, **path_summary(units[:n]),
                         "vs_mine": paired(mine, units)})
        out["sets"][test_set.name] = rows
    if not out["sets"]:
        raise ValueError(f"{results.method!r} has no units of {suite.id}'s sets")
    if plot is not None:
        out["plot"] = str(plot_paths(results, published_set_units(sets, results), plot))
    return out


def published_set_units(sets: dict, results) -> dict:
    """{set: {method: units}} of the published methods, cut to the user's paths."""
    return {name: {m: u[:len(mine)] for m, u in sets.get(name, {}).get("per_path", {}).items()}
            for name, mine in results.units.items()}


def plot_paths(results, published: dict, path) -> Path:
    """One panel per test set: every method's per-path leakage (log scale, a stopped run at the
    top), the user's method first and marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sets = list(results.units)
    fig, axes = plt.subplots(len(sets), 1, figsize=(10, 3.2 * len(sets)), squeeze=False)
    for ax, name in zip(axes[:, 0], sets, strict=True):
        methods = {results.method: results.units[name],
                   **{m: u for m, u in published[name].items() if not m[-3:-1] == "-s"}}
        values = [median_leakage(u) for u in methods.values()]
        finite = np.concatenate([v[np.isfinite(v)] for v in values] + [[1.0]])
        top = finite.max() * 10
        ax.boxplot([np.where(np.isfinite(v), np.maximum(v, PLOT_FLOOR), top) for v in values],
                   tick_labels=list(methods), showfliers=True)
        ax.set_yscale("log")
        ax.set_ylabel("leakage per path")
        ax.set_title(f"{results.robot}, {name} set: {results.method} (first) and the published "
                     f"rows; a stopped run drawn at the top, below {PLOT_FLOOR:g} at "
                     f"{PLOT_FLOOR:g}", fontsize=9)
        ax.get_xticklabels()[0].set_fontweight("bold")
        ax.tick_params(axis="x", rotation=60, labelsize=7)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def markdown(comparison: dict) -> str:
    """The comparison as Markdown tables (what ``ikgym compare`` prints)."""
    from ..leaderboard import code, md

    def fmt(v):
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:.4g}"
        if isinstance(v, list):
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        return md(str(v))

    lines = [f"# {md(comparison['method'])} on {comparison['suite']}, {comparison['robot']}", ""]
    if "rows" in comparison:
        keys = list(comparison["rows"][0])
        lines += ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
        lines += ["| " + " | ".join(fmt(r.get(c)) for c in keys) + " |"
                  for r in comparison["rows"]]
        return "\n".join(lines) + "\n"
    cols: tuple = ("method", "failure_rate", "leakage_median", "leakage_closed_mean", "paths")
    tests: tuple = ("fails_only_mine", "fails_only_theirs", "p_failure", "lower", "higher",
                    "p_sign", "median_difference", "ci95", "p_wilcoxon")
    for name, rows in comparison["sets"].items():
        lines += [f"## {name} set", "", "| " + " | ".join(cols + tests) + " |",
                  "|" + "---|" * (len(cols) + len(tests))]
        for r in rows:
            vs = r.get("vs_mine", {})
            lines.append("| " + " | ".join([code(r["method"]) if r is rows[0] else
                                            md(r["method"])] + [fmt(r.get(c)) for c in cols[1:]]
                                           + [fmt(vs.get(t)) for t in tests]) + " |")
        lines.append("")
    if "plot" in comparison:
        lines.append(f"plot: {comparison['plot']}")
    return "\n".join(lines) + "\n"


def dumps(comparison: dict) -> str:
    return json.dumps(comparison, indent=1, allow_nan=False) + "\n"
