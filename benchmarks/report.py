"""``ikgym report``: the tables of README.md and docs/**/*.md, generated from the published files.

A Markdown file marks a generated table as a block::

    <!-- report:heldout-planar3r -->
    ... generated, replaced on every run ...
    <!-- /report:heldout-planar3r -->

and ``ikgym report`` rewrites every block from the files in ``docs/results/`` (``--results``):

``leaderboard-<robot>``
    ``leaderboard-<robot>.json`` (the leaderboard.json of ``ikgym bench --robot <robot>``):
    the robot's leaderboard table;
``heldout-<robot>``
    ``heldout.json`` (``ikgym bench --heldout N`` / ``ikgym heldout``): both test sets' rows, the
    planner's compute and the spread of its restarts, the amortised models' costs;
``heldout-summary``, ``heldout-summary-shifted``
    ``heldout.json``: each robot's model (shifted) test set, the planner, ej-ritz, pinv, the
    best amortised model and every RL group, the primary endpoints and their paired tests;
``mismatch-summary``, ``mismatch-summary-shifted``
    ``heldout-mismatch.json`` (``python -m ikgym.benchmarks.studies.mismatch``): the same rows
    with the env's dynamics off the model's;
``label-sweep``
    ``label-sweep.json`` (``python -m ikgym.benchmarks.studies.label_sweep``): per robot and
    label count, every guarded amortised model's primary endpoints on the model test set and the
    compute before its first test path, then the planner's row;
``rl-budget``
    ``rl-budget.json`` (``python -m ikgym.benchmarks.studies.rl_budget``): per robot, each RL
    group of each budget, its training compute and primary endpoints on the model test set;
``rl-budget-mismatch``
    ``rl-budget-mismatch.json`` (``rl_budget --plant``): the same on the mismatch plant, for
    agents trained on the model and on the plant;
``heldout-answer``
    the README's answer in words (:mod:`.answer`), from ``heldout.json``, ``rl-budget.json``
    and the two mismatch files;
``validation``
    ``validation.json`` (``python -m ikgym.benchmarks.studies.validation``): per robot, the
    guarded failures and median leakage at each candidate guard margin on the validation
    paths, the margin chosen and the best amortised model;
``speed``
    ``speed.json`` (``python -m ikgym.benchmarks.perf.env_speed --targets``): the single envs'
    and the vector envs' steps/s against their references and targets (``met``: the CPU-time
    ratio of a single env, the steps/s of a vector env, at or above its target), or any
    ``{"columns": [...], "rows": [{column: value}, ...]}`` as one table;
``core-speed``
    ``core-speed.json`` (``python -m ikgym.benchmarks.perf.speed --out``): the batched models
    and inverses, and the Ritz fits against the paper's 5 s;
``fit-speed``
    ``fit_speed.json`` (``python -m ikgym.benchmarks.perf.fit_speed --out``): every README fit
    command's wall, fit and process CPU time, with and without BLAS threads;
``cold-start``
    ``cold-start.json`` (``python -m ikgym.benchmarks.perf.cold_start``): with an empty numba
    cache, the README snippet's first step and when it runs compiled, the snippet waiting for
    the compiler, a cold ``ikgym bench --quick``; a warm process beside CartPole-v1's;
``cold-start-summary``
    ``cold-start.json``: the same figures as one sentence (the README's);
``opt-levels``
    ``opt-levels.json`` (``python -m ikgym.benchmarks.perf.opt_levels``): ``kinematic_step``'s
    compile and the vector Planar3R-v0's steps/s at each ``NUMBA_OPT``;
``start-time``
    ``start-time.json`` (``python -m ikgym.benchmarks.perf.start_time``): the median start of
    ``ikgym --version`` and every ``COMMAND --help`` beside ``python -c "import gymnasium"``;
``urdf-kernels``
    ``urdf_speed.json`` (``python -m ikgym.benchmarks.perf.urdf_speed --out``): the compiled
    kinematic tree's cost per configuration beside Pinocchio's and the numpy path's;
``agents``
    ``agents/*.json`` (the path agents' cards that ``studies.publish`` copies): per group of
    robot, plant (``--plant``), algorithm, basis, rows (``--n-envs``) and decisions, the seeds,
    the wall time per seed and the final validation return (the learning curve's last point);
``soak``
    ``soak.json`` (``python -m ikgym.benchmarks.perf.soak``): one long episode per env id, its
    steps, episodes, non-finite values and resident memory;
``peers``
    ``peers.json`` (``python -m ikgym.benchmarks.studies.peers_results``): mink and pink beside
    pinv, dc and ej-ritz per robot, and the joint-limit study;
``repeatability``
    ``repeatability.json`` (``python -m ikgym.benchmarks.studies.repeatability``): per robot and
    method, the distance at the end of the K cycles, the last cycle's own drift and the distance
    after a rest at A (lag or drift).

``--check`` writes nothing and exits 1 when a block differs from what the files give (the test
suite runs it). A block whose name is not one of :data:`BLOCKS` is an error; a file without
blocks, or without some of them, is fine, but a run that finds no block at all is an error (not
the repository, or the wrong files). A result file is read as data: bounded in size and nesting,
strict JSON with finite numbers only (its writers write null for a figure that does not exist,
shown as ``-``), and every text it holds is escaped where it reaches a page
(:func:`ikgym.benchmarks.leaderboard.md`): a name never breaks a table nor brings markup or HTML.
"""

from __future__ import annotations

import math
import re
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..fitting.files import parse_json, read_bounded, write_atomic
from ..robots.validation import printable, shown
from .answer import answer
from .leaderboard import Markdown, code, fmt, markdown, md

ROBOTS = ("planar3r", "puma560", "panda")
#: the robots with a published leaderboard: the held-out ones and the MJCF Panda
BOARDS = (*ROBOTS, "panda-mjcf")
BLOCKS = (*(f"leaderboard-{r}" for r in BOARDS), *(f"heldout-{r}" for r in ROBOTS),
          "heldout-summary", "heldout-summary-shifted", "mismatch-summary",
          "mismatch-summary-shifted", "validation", "label-sweep", "rl-budget",
          "rl-budget-mismatch", "speed", "core-speed",
          "fit-speed", "urdf-kernels", "agents", "peers", "repeatability", "soak", "amortized",
          "start-time", "cold-start", "cold-start-summary", "opt-levels", "heldout-answer")
#: the file each block reads, in the results folder
SOURCES = {**{f"leaderboard-{r}": f"leaderboard-{r}.json" for r in BOARDS},
           **{f"heldout-{r}": "heldout.json" for r in ROBOTS}, "heldout-summary": "heldout.json",
           "heldout-summary-shifted": "heldout.json", "validation": "validation.json",
           "mismatch-summary": "heldout-mismatch.json", "label-sweep": "label-sweep.json",
           "rl-budget": "rl-budget.json", "rl-budget-mismatch": "rl-budget-mismatch.json",
           "mismatch-summary-shifted": "heldout-mismatch.json",
           "speed": "speed.json", "core-speed": "core-speed.json", "fit-speed": "fit_speed.json",
           "urdf-kernels": "urdf_speed.json", "agents": "agents", "peers": "peers.json",
           "repeatability": "repeatability.json",
           "soak": "soak.json", "amortized": "amortized-study.json",
           "start-time": "start-time.json", "cold-start": "cold-start.json",
           "cold-start-summary": "cold-start.json", "opt-levels": "opt-levels.json",
           "heldout-answer": "heldout.json"}
#: the files the held-out answer reads (:func:`~.answer.answer`'s arguments)
ANSWER_SOURCES = ("heldout.json", "rl-budget.json", "heldout-mismatch.json",
                  "rl-budget-mismatch.json")
#: a block's opening or closing marker; a name stops at a space or an angle bracket, so one
#: pass over the page finds every marker (a lazy block pattern was quadratic in the markers)
MARK = re.compile(r"<!-- (/?)report:([^\s<>]*) -->")
MAX_BYTES = 1 << 26  #: most bytes of a result file (12 times the largest published one)
MAX_CARD_BYTES = 1 << 20  #: most bytes of an agent card (a published one is 2 kB)
MAX_PAGE_BYTES = 1 << 24  #: most bytes of a Markdown page
#: the held-out table's columns (heldout.json rows)
#: the repeatability table's columns (repeatability.json rows)
REPEATABILITY_COLUMNS = ("method", "repeatability_drift_K", "repeatability_drift_last",
                         "repeatability_drift_rest", "cycle_tracking_max", "cycle_end_task_error")
#: the peers' tables' columns (peers.json rows, and its joint-limit study)
PEERS_COLUMNS = ("method", "final_error", "time_to_1e-3", "leakage_mean", "repeatability_drift_1",
                 "repeatability_drift_K", "cycle_tracking_max", "cycle_end_task_error",
                 "cycle_limits_kept", "failed")
LIMITS_COLUMNS = ("method", "cycles", "repeatability_drift_1", "repeatability_drift_K",
                  "cycle_tracking_max", "limit_violation", "limits_kept", "failed")
SINGLE_COLUMNS = ("env", "engine", "steps_per_s", "ratio", "cpu_ratio", "target_ratio", "met")
VECTOR_COLUMNS = ("env", "num_envs", "engine", "steps_per_s", "ratio", "cpu_steps_per_s",
                  "target_steps_per_s", "met")
FIT_SPEED_COLUMNS = ("command", "BLAS", "wall_s", "fit_s", "process_cpu_s", "rule", "points",
                     "converged")
URDF_KERNEL_COLUMNS = ("arm, task", "compiled tree [us/config]",
                       "pinocchio computeAllTerms loop [us/config]",
                       "numpy path terms [us/config]")
AMORTIZED_COLUMNS = ("robot", "model", "infeasible", "paths", "mean", "median", "gain_median",
                     "train_seconds", "infer_seconds_per_path")
AGENT_COLUMNS = ("robot", "plant", "algo", "basis", "n_envs", "seeds", "decisions", "wall_s_mean",
                 "wall_s_range", "final_return_mean", "final_return_sd", "final_return_range")
#: most agent cards the agents block reads
MAX_CARDS = 4096
SOAK_COLUMNS = ("id", "steps", "asked", "episodes", "terminated", "non_finite", "rss_warm_mb",
                "rss_growth_mb")
HELDOUT_COLUMNS = ("method", "seeds", "failure_rate", "failure_ci95", "leakage_median",
                   "median_ci95", "vs_ritz", "vs_planner", "vs_best_amortized",
                   "leakage_closed", "drift_K_median", "gain_median", "leaves_box", "fell_back",
                   "pareto")


def _escaped(text) -> str:
    """A path, key or message in a message: escaped as :func:`printable` escapes it (terminal
    escapes shown, not run), without its quotes."""
    return printable(str(text), limit=1000)[1:-1]


def _non_finite(data) -> str | None:
    """The field of the first non-finite number in ``data`` (``a.b[2].c``), or None. JSON has
    no such numbers, but 1e400 parses as inf."""
    stack = [(data, "")]
    while stack:
        value, where = stack.pop()
        if isinstance(value, float) and not math.isfinite(value):
            return where
        if isinstance(value, dict):
            stack += [(v, f"{where}.{_escaped(k)}" if where else _escaped(k))
                      for k, v in reversed(value.items())]
        elif isinstance(value, list):
            stack += [(v, f"{where}[{i}]") for i, v in reversed(list(enumerate(value)))]
    return None


def load(results: Path, name: str, limit: int = MAX_BYTES) -> dict:
    """A result file's object: bounded, strict JSON, finite numbers only (parsed and checked
    once per content: heldout.json feeds four blocks, which never modify it)."""
    file = results / name
    return _parse(read_bounded(file, limit, _escaped(file)), _escaped(file))


@lru_cache(maxsize=2)
def _parse(text: bytes, file: str) -> dict:
    data = parse_json(text, file)
    if not isinstance(data, dict):
        raise ValueError(f"{file} must hold a JSON object")
    where = _non_finite(data)
    if where is not None:
        raise ValueError(f"{file}: {where} is not a finite number; a result file holds "
                         f"finite numbers, and null for a figure that does not exist")
    return data


@contextmanager
def _reading(file: Path):
    """A result file's layout errors (a missing key, a wrong type) as one ValueError naming it."""
    try:
        yield
    except (KeyError, TypeError, AttributeError, IndexError, OverflowError, RecursionError) as err:
        what = f"no {shown(err.args[0])}" if isinstance(err, KeyError) and err.args else \
            f"{type(err).__name__}: {_escaped(err)}"
        raise ValueError(f"{_escaped(file)} does not hold what ikgym report reads ({what})") \
            from None


def table(columns, rows) -> list[str]:
    return ["| " + " | ".join(md(c) for c in columns) + " |", "|" + "---|" * len(columns),
            *("| " + " | ".join(fmt(r.get(c)) for c in columns) + " |" for r in rows)]


def _rows(data: dict, key: str, file: Path, required=()) -> list[dict]:
    """The list of objects under ``key``, each holding the ``required`` fields."""
    rows = data.get(key)
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise ValueError(f"{_escaped(file)} must hold a list of objects under {printable(key)}")
    for i, r in enumerate(rows):
        missing = [c for c in required if c not in r]
        if missing:
            raise ValueError(f"{_escaped(file)}: {_escaped(key)}[{i}] has no {', '.join(missing)}; "
                             f"each row holds {', '.join(required)}")
    return rows


def heldout_block(results: Path, robot: str) -> str:
    file = results / "heldout.json"
    data = load(results, "heldout.json").get(robot)
    if not isinstance(data, dict):
        raise ValueError(f"{_escaped(file)} has no results for {robot}; run "
                         f"ikgym bench --robot {robot} --heldout N")
    meta = data["meta"]
    out = ["*Partial: the run was stopped after the sets below.*", ""] if meta.get("partial") \
        else []
    sets = _section(data, "sets", file)
    if not sets:
        raise ValueError(f"{_escaped(file)} has no test sets for {robot}")
    for name, s in sets.items():
        plan = s["costs"].get("planner", {})
        starts = ""
        if "at_best_median" in plan:  # the spread of the planner's restarts
            starts = (f" The best was reached by a median of {fmt(plan['at_best_median'])} of "
                      f"its {fmt(plan.get('starts'))} starts, by one start only on "
                      f"{fmt(plan.get('single_start'))} of the paths.")
        out += [f"**{md(name)} test set**: {fmt(s['paths'])} paths "
                f"({', '.join(f'{md(k)} {fmt(v)}' for k, v in s['families'].items() if v)}), "
                f"{fmt(meta.get('cycles', 3))} cycles each. Planner: "
                f"{fmt(plan.get('seconds_per_path'))} s "
                f"and {fmt(plan.get('evaluations_per_path'))} surrogate evaluations per path, "
                f"optimum on the residual box for {fmt(plan.get('on_box'))} of the paths."
                f"{starts}", "",
                *table(HELDOUT_COLUMNS, _rows(s, "rows", file, ("method",))), ""]
    costs = next(iter(sets.values()))["costs"]
    am = [(k, v) for k, v in costs.items() if k.startswith("amortized-")]
    if am:
        labels = meta.get("label_paths") or {
            "paths": len(data["labels"]["units"]),
            "seconds": sum(u["seconds"] for u in data["labels"]["units"])}
        out += [f"Amortised models: planner labels of {fmt(labels['paths'])} training "
                f"paths took {fmt(labels['seconds'])} s in all; training and "
                f"per-path inference:", "",
                *table(("model", "train_seconds", "infer_seconds_per_path"),
                       [{"model": k, **v} for k, v in am]), ""]
    agents = [(k, v) for k, v in costs.items() if "env_steps" in v]
    if agents:
        out += ["RL agents' training:", "",
                *table(("agent", "decisions", "env_steps", "wall_time_s"),
                       [{"agent": k, **v} for k, v in agents]), ""]
    return "\n".join(out)


#: the summary's rows: the references and the best amortised model (each robot's
#: ``meta.best_amortized``, chosen on validation paths), guarded and not; agent groups join them
SUMMARY_METHODS = ("planner", "ej-ritz", "ej-ritz+guard", "pinv")
SUMMARY_COLUMNS = ("robot", "method", "seeds", "failure_rate", "failure_ci95",
                   "leakage_median", "median_ci95", "vs_ritz", "vs_planner", "vs_best_amortized",
                   "leakage_closed")
SWEEP_COLUMNS = ("robot", "model", "labels", "paths", "label_seconds", "train_seconds",
                 "failure_rate", "leakage_median", "median_ci95", "vs_ritz")
BUDGET_COLUMNS = ("robot", "method", "decisions", "seeds", "env_steps", "wall_time_s",
                  "validation_final", "validation_change", "failure_rate", "leakage_median",
                  "median_ci95", "vs_ritz", "vs_planner", "vs_best_amortized")
VALIDATION_COLUMNS = ("robot", "margin", "methods", "failures", "leakage_median", "fell_back",
                      "chosen")


def heldout_summary(results: Path, kind: str = "model", name: str = "heldout.json") -> str:
    """Each robot's ``kind`` of test set (model, shifted) in the held-out file ``name``: the
    planner, ej-ritz, pinv, the best amortised model (chosen on validation paths) and every RL
    group (a row with seeds), as the README answers the study's question."""
    rows = []
    for robot, data in load(results, name).items():
        if isinstance(data, dict) and kind in data.get("sets", {}):
            best = str(data["meta"].get("best_amortized"))
            shown = {*SUMMARY_METHODS, best, best.removesuffix("+guard")}
            rows += [{"robot": robot, **r} for r in _rows(data["sets"][kind], "rows",
                                                          results / name, ("method",))
                     if r["method"] in shown or isinstance(r.get("seeds"), int)]
    return "\n".join(table(SUMMARY_COLUMNS, rows))


def validation_block(results: Path) -> str:
    """Per robot, the validation study's margin table, the chosen margin marked, then the
    choices in a sentence."""
    data, file = load(results, "validation.json"), results / "validation.json"
    rows, chosen = [], []
    for robot, found in data.items():
        if isinstance(found, dict) and "margins" in found:
            rows += [{"robot": robot, **r, "chosen": r["margin"] == found["margin"]}
                     for r in _rows(found, "margins", file, ("margin",))]
            chosen.append(f"{md(robot)}: margin {fmt(found['margin'])}, best amortised "
                          f"{code(found['best_amortized'])} ({fmt(found['paths'])} paths, seed "
                          f"{fmt(found['seed'])})")
    return "\n".join([*table(VALIDATION_COLUMNS, rows), "", "Chosen: " + "; ".join(chosen)
                      + "."])


def label_sweep_block(results: Path) -> str:
    """The amortised models under the guard at every label count, robot by robot, each robot's
    followed by the planner's row (its compute is per test path)."""
    data, file = load(results, "label-sweep.json"), results / "label-sweep.json"
    rows = []
    for robot, found in data.items():
        if isinstance(found, dict) and "rows" in found:
            rows += [{"robot": robot, **r} for r in _rows(found, "rows", file, ("model",))
                     if r.get("guarded") is True]
            rows.append({"robot": robot, "model": "planner", **found["planner"]})
    return "\n".join(table(SWEEP_COLUMNS, rows))


def rl_budget_block(results: Path, name: str = "rl-budget.json") -> str:
    """Every RL group of every budget, guarded and not, robot by robot."""
    data, file = load(results, name), results / name
    rows = [{"robot": robot, **r} for robot, found in data.items()
            if isinstance(found, dict) and "rows" in found
            for r in _rows(found, "rows", file, ("method",))]
    return "\n".join(table(BUDGET_COLUMNS, rows))


def leaderboard_block(results: Path, robot: str) -> str:
    file = results / f"leaderboard-{robot}.json"
    data = load(results, file.name)
    rows = [r for r in _rows(data, "rows", file, ("robot", "method")) if r["robot"] == robot]
    if not rows:
        raise ValueError(f"{_escaped(file)} has no rows for {robot}")
    text = markdown(rows, data["meta"])
    return text[text.index(f"## {robot}"):].rstrip() + "\n"


def _met(rows: list[dict], measured: str, target: str) -> list[dict]:
    """The rows with ``met``: whether ``measured`` reaches ``target`` (blank without a target)."""
    def verdict(r):
        m, t = r.get(measured), r.get(target)
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (m, t)):
            return None
        return "met" if m >= t else "not met"
    return [{**r, "met": verdict(r)} for r in rows]


def speed_block(results: Path) -> str:
    data, file = load(results, "speed.json"), results / "speed.json"
    if "single" in data:  # env_speed --targets: single envs, then vector envs
        single = _met(_rows(data, "single", file, ("env",)), "cpu_ratio", "target_ratio")
        vector = _met(_rows(data, "vector", file, ("env",)), "steps_per_s", "target_steps_per_s")
        return "\n".join([*table(SINGLE_COLUMNS, single), "",
                          *table(VECTOR_COLUMNS, vector)]) + "\n"
    columns = _columns(data, file)
    return "\n".join(table(columns, _rows(data, "rows", file, columns[:1]))) + "\n"


def _columns(data: dict, file: Path, where: str = "") -> list[str]:
    columns = data.get("columns")
    if not (isinstance(columns, list) and columns and all(isinstance(c, str) for c in columns)):
        raise ValueError(f"{_escaped(file)} must hold a list of column names{where}")
    return columns


def _results(results: Path, name: str) -> dict:
    """The ``results`` object of a perf script's file (``{"manifest", "results"}``)."""
    out = load(results, name).get("results")
    if not isinstance(out, dict):
        raise ValueError(f"{_escaped(results / name)} must hold a results object")
    return out


def _section(data: dict, key: str, file: Path) -> dict:
    out = data.get(key)
    if not isinstance(out, dict):
        raise ValueError(f"{_escaped(file)} must hold an object under {printable(key)}")
    return out


def core_speed_block(results: Path) -> str:
    data, file = _results(results, "core-speed.json"), results / "core-speed.json"
    out = []
    for key in ("models", "fits"):
        part = _section(data, key, file)
        columns = _columns(part, file, f" under {key!r}")
        out += [*table(columns, _rows(part, "rows", file, columns[:1])), ""]
    return "\n".join(out).rstrip() + "\n"


def fit_speed_block(results: Path) -> str:
    data, file = _results(results, "fit_speed.json"), results / "fit_speed.json"
    rows = []
    for command in data:
        for blas, r in _section(data, command, file).items():
            if not isinstance(r, dict):
                raise ValueError(f"{_escaped(file)} must hold an object under "
                                 f"{printable(command)}: {printable(blas)}")
            rows.append({"command": code(command), "BLAS": blas, "wall_s": r.get("wall [s]"),
                         "fit_s": r.get("fit [s]"), "process_cpu_s": r.get("process cpu [s]"),
                         "rule": r.get("rule"), "points": r.get("points"),
                         "converged": "yes" if r.get("converged") else r.get("error", "no")})
    return "\n".join(table(FIT_SPEED_COLUMNS, rows)) + "\n"


#: the figures of cold-start.json, in the order and words the table gives them
COLD_START = {
    "first_step_auto_s": 'first step of the README snippet (`kernel="auto"`, on numpy)',
    "compiled_after_s": "the same process, first step of an episode on the compiled kernel",
    "first_step_numba_s": 'first step with `kernel="numba"` (waits for the compiler)',
    "bench_quick_s": "`ikgym bench --quick`",
    "warm_make_reset_step_s": "a warm process: import, make, reset, step (filled cache; the "
                              "first episode runs on numpy)",
    "cartpole_make_reset_step_s": "the same for Gymnasium's `CartPole-v1`",
    "warm_compiled_after_s": "a warm process to its first compiled step (the second episode's: "
                             "numba imported, the kernel loaded from the cache)",
}


def cold_start_block(results: Path) -> str:
    data, file = _results(results, "cold-start.json"), results / "cold-start.json"
    missing = [k for k in COLD_START if k not in data]
    if missing:
        raise ValueError(f"{_escaped(file)} has no {', '.join(missing)}")
    rows = [{"what": Markdown(what), "seconds": data[key]} for key, what in COLD_START.items()]
    bench = _section(data, "bench_compile_s", file)
    rows.insert(list(COLD_START).index("bench_quick_s") + 1, {"what": Markdown(
        f"its compile of {_names(bench)}, side by side before its workers start"),
        "seconds": max(bench.values())})
    rows += [{"what": Markdown(f"compiling `{name}` alone (`python -m ikgym.envs.warmup "
                               f"{name}`)"), "seconds": seconds}
             for name, seconds in _section(data, "compile_s", file).items()]
    load = data.get("load_average")
    note = (f"\nLoad average {fmt(load[0])} at the start, {fmt(load[1])} at the end (2 cores)."
            if isinstance(load, list) and len(load) == 2 else "")
    return "\n".join(table(("what", "seconds"), rows)) + "\n" + note


def _names(kernels: dict) -> str:
    return " and ".join(f"`{name}`" for name in kernels)


def cold_start_summary(results: Path) -> str:
    cold_start_block(results)  # the same checks
    d = _results(results, "cold-start.json")
    return (f"With an empty numba cache the first step comes {fmt(d['first_step_auto_s'])} s "
            f"after the start of Python, on numpy, and the env runs compiled from "
            f"{fmt(d['compiled_after_s'])} s on (`kernel=\"numba\"` waits "
            f"{fmt(d['first_step_numba_s'])} s for the compiler, a cold `ikgym bench --quick` "
            f"{fmt(d['bench_quick_s'])} s); a warm process takes "
            f"{fmt(d['warm_make_reset_step_s'])} s, CartPole-v1's "
            f"{fmt(d['cartpole_make_reset_step_s'])} s, and runs compiled from "
            f"{fmt(d['warm_compiled_after_s'])} s on.")


OPT_LEVEL_COLUMNS = ("NUMBA_OPT", "compile_s", "steps_per_s")


def opt_levels_block(results: Path) -> str:
    data, file = _results(results, "opt-levels.json"), results / "opt-levels.json"
    rows = _rows(data, "levels", file, OPT_LEVEL_COLUMNS)
    return "\n".join(table(OPT_LEVEL_COLUMNS, rows)) + "\n"


def start_time_block(results: Path) -> str:
    data, file = _results(results, "start-time.json"), results / "start-time.json"
    medians = _section(data, "median_s", file)
    rows = [{"command": code(name), "median_s": seconds} for name, seconds in medians.items()]
    return "\n".join(table(("command", "median_s"), rows)) + "\n"


def urdf_kernels_block(results: Path) -> str:
    file = results / "urdf_speed.json"
    kernels = _section(_results(results, "urdf_speed.json"), "kernel", file)
    rows = [{"arm, task": arm, **_section(kernels, arm, file)} for arm in kernels]
    return "\n".join(table(URDF_KERNEL_COLUMNS, rows)) + "\n"


def _number(value, what: str, file: Path) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{_escaped(file)} must hold a number as {what}")
    return float(value)


def agents_block(results: Path) -> str:
    folder = results / "agents"
    cards = sorted(folder.glob("*.json"))[:MAX_CARDS + 1] if folder.is_dir() else []
    if not cards or len(cards) > MAX_CARDS:
        raise ValueError(f"{_escaped(folder)} must hold 1 to {MAX_CARDS} agent cards")
    groups: dict[tuple, list[dict]] = {}
    for file in cards:
        card = load(folder, file.name, MAX_CARD_BYTES)
        curve = card.get("learning_curve")
        if not (isinstance(curve, list) and curve and isinstance(curve[-1], list)
                and len(curve[-1]) == 2):
            raise ValueError(f"{_escaped(file)} must hold a learning_curve of [decisions, return] "
                             f"pairs")
        with _reading(file):
            key = (*(card.get(k) for k in ("robot", "algo", "basis")), card.get("n_envs", 1),
                   card.get("decisions"), card.get("plant"))
            groups.setdefault(key, []).append({
                "seed": card.get("seed"),
                "final": _number(curve[-1][1], "the learning curve's last return", file),
                "wall": _number(card.get("wall_time_s"), "wall_time_s", file)})
    rows = []
    for (robot, algo, basis, n_envs, decisions, plant), members in groups.items():
        final = np.array([m["final"] for m in members])
        wall = np.array([m["wall"] for m in members])
        rows.append({"robot": robot, "plant": plant, "algo": algo, "basis": basis,
                     "n_envs": n_envs,
                     "seeds": len(members),
                     "decisions": decisions,
                     "wall_s_mean": float(wall.mean()),
                     "wall_s_range": [float(wall.min()), float(wall.max())],
                     "final_return_mean": float(final.mean()),
                     "final_return_sd": float(final.std(ddof=1)) if len(final) > 1 else None,
                     "final_return_range": [float(final.min()), float(final.max())]})
    return "\n".join(table(AGENT_COLUMNS, rows)) + "\n"


def peers_block(results: Path) -> str:
    file = results / "peers.json"
    data = load(results, "peers.json")
    rows, bench = _rows(data, "rows", file, ("robot", "method")), data.get("bench", {})
    out: list[str] = []
    for robot in dict.fromkeys(r["robot"] for r in rows):
        cycles = bench.get(robot, {}).get("cycles") if isinstance(bench, dict) else None
        out += [f"**{md(robot)}** (K = {fmt(cycles)})", "",
                *table(PEERS_COLUMNS, [r for r in rows if r["robot"] == robot]), ""]
    limits = data.get("limits")
    if isinstance(limits, dict):
        out += [f"**limits** ({fmt(limits.get('robot'))}, {fmt(limits.get('joint'))} limited to "
                f"{fmt(limits.get('limits'))} rad instead of {fmt(limits.get('urdf_limits'))})",
                "", *table(LIMITS_COLUMNS, _rows(limits, "rows", file, ("method",)))]
    return "\n".join(out).rstrip() + "\n"


def repeatability_block(results: Path) -> str:
    file = results / "repeatability.json"
    data = load(results, file.name)
    rows = _rows(data, "rows", file, ("robot", "method"))
    manifest = data.get("manifest", {}) if isinstance(data, dict) else {}
    out = [f"K = {fmt(manifest.get('cycles'))} cycles, then {fmt(manifest.get('rest_s'))} s at A;"
           f" drift in rad, tracking in the task's units", ""]
    for robot in dict.fromkeys(r["robot"] for r in rows):
        out += [f"**{md(robot)}**", "",
                *table(REPEATABILITY_COLUMNS, [r for r in rows if r["robot"] == robot]), ""]
    return "\n".join(out).rstrip() + "\n"


def soak_block(results: Path) -> str:
    file = results / "soak.json"
    return "\n".join(table(SOAK_COLUMNS, _rows(load(results, "soak.json"), "rows", file,
                                               SOAK_COLUMNS))) + "\n"


def amortized_block(results: Path) -> str:
    file = results / "amortized-study.json"
    return "\n".join(table(AMORTIZED_COLUMNS, _rows(load(results, file.name), "rows", file,
                                                    ("robot", "model"))))


def render(name: str, results: Path) -> str:
    if name not in BLOCKS:
        raise ValueError(f"unknown report block {printable(name)}; known: {', '.join(BLOCKS)}")
    kind, _, robot = name.partition("-")
    with _reading(results / SOURCES[name]):
        if name == "heldout-answer":
            body = answer(*(load(results, f) for f in ANSWER_SOURCES))
        elif name.startswith(("heldout-summary", "mismatch-summary")):
            body = heldout_summary(results, "shifted" if name.endswith("shifted") else "model",
                                   SOURCES[name])
        elif name == "validation":
            body = validation_block(results)
        elif name == "label-sweep":
            body = label_sweep_block(results)
        elif name.startswith("rl-budget"):
            body = rl_budget_block(results, SOURCES[name])
        elif kind == "heldout":
            body = heldout_block(results, robot)
        elif kind == "leaderboard":
            body = leaderboard_block(results, robot)
        else:
            body = {"peers": peers_block, "core-speed": core_speed_block,
                    "fit-speed": fit_speed_block, "urdf-kernels": urdf_kernels_block,
                    "agents": agents_block, "soak": soak_block, "amortized": amortized_block,
                    "repeatability": repeatability_block,
                    "speed": speed_block, "start-time": start_time_block,
                    "cold-start": cold_start_block,
                    "cold-start-summary": cold_start_summary,
                    "opt-levels": opt_levels_block}[name](results)
    return body if body.endswith("\n") else body + "\n"


def blocks(text: str, where: str = "") -> list[tuple[str, int, int]]:
    """(name, start, end) of every block's body in ``text``, in one pass over its markers;
    ValueError on an unknown name, a block not closed, nested or sharing its marker's line, or
    a close without its block."""
    found, opened = [], None
    for m in MARK.finditer(text):
        closing, name = m.group(1), m.group(2)
        if name not in BLOCKS:
            raise ValueError(f"{where}: unknown report block {printable(name)}; known: "
                             f"{', '.join(BLOCKS)}")
        if opened is not None and not (closing and opened.group(2) == name):
            raise ValueError(f"{where}: <!-- report:{opened.group(2)} --> is not closed "
                             f"(<!-- /report:{opened.group(2)} -->) before the next marker")
        if closing:
            if opened is None:
                raise ValueError(f"{where}: <!-- /report:{name} --> closes no open block")
            found.append((name, opened.end() + 1, m.start()))
            opened = None
        elif text[m.end():m.end() + 1] != "\n":
            raise ValueError(f"{where}: <!-- report:{name} --> must end its line")
        else:
            opened = m
    if opened is not None:
        raise ValueError(f"{where}: <!-- report:{opened.group(2)} --> is not closed "
                         f"(<!-- /report:{opened.group(2)} -->)")
    return found


def regenerate(text: str, results: Path, where: str = "") -> str:
    """``text`` with every block rewritten; ValueError on an unknown or unclosed block."""
    cache: dict[str, str] = {}
    out, last = [], 0
    for name, start, end in blocks(text, where):
        if name not in cache:
            cache[name] = render(name, results)
        out += [text[last:start], cache[name]]
        last = end
    return "".join(out) + text[last:]


def markdown_files(root: Path) -> list[Path]:
    files = [root / "README.md"] if (root / "README.md").is_file() else []
    docs = root / "docs"
    return files + (sorted(p for p in docs.rglob("*.md") if p.is_file()) if docs.is_dir()
                    else [])


REPOSITORY = "the repository (the folder holding README.md, docs/ and docs/results/)"


def _page(file: Path) -> str:
    try:
        return read_bounded(file, MAX_PAGE_BYTES, _escaped(file)).decode()
    except UnicodeDecodeError:
        raise ValueError(f"{_escaped(file)} is not UTF-8 text") from None


def report(root=".", results=None, check: bool = False, files=None) -> list[str]:
    """Regenerate (or with ``check`` compare) the blocks; returns the files that differ.
    ValueError when there is nothing to regenerate: ``root`` is not the repository (no
    README.md nor docs/), or none of the files holds a block, or the results folder is
    missing."""
    root = Path(root)
    if files:
        pages = [Path(x) for x in files]
    elif not root.is_dir():
        raise ValueError(f"--root {printable(str(root))} is not a folder; give {REPOSITORY}")
    else:
        pages = markdown_files(root)
        if not pages:
            raise ValueError(f"--root {printable(str(root))} holds no README.md and no docs/*.md; "
                             f"give {REPOSITORY}")
    texts = {f: text for f in pages if MARK.search(text := _page(f))}  # the pages with blocks
    if not texts:
        raise ValueError(f"no report block (<!-- report:NAME -->) in "
                         f"{printable(', '.join(map(str, pages)))}; nothing to regenerate: give "
                         f"{REPOSITORY}, or Markdown files with blocks")
    results = Path(results) if results else root / "docs" / "results"
    if not results.is_dir():
        raise ValueError(f"no results folder {printable(str(results))}; give --results, or as "
                         f"--root {REPOSITORY}")
    differ = []
    for f, text in texts.items():
        new = regenerate(text, results, _escaped(f))
        if new != text:
            differ.append(str(f))
            if not check:
                write_atomic(f, new)
    return differ


def add_command(sub) -> None:
    r = sub.add_parser("report", help="regenerate the report blocks of README.md and docs/ "
                       "from docs/results/",
                       description="Rewrite every <!-- report:NAME --> block of README.md and "
                       "docs/**/*.md from the published result files in docs/results/; with "
                       "--check, write nothing and exit 1 where a block differs.")
    r.add_argument("--root", default=".", help="the repository (README.md, docs/)")
    r.add_argument("--results", help="the published results (default <root>/docs/results)")
    r.add_argument("--check", action="store_true", help="write nothing; exit 1 if a block "
                   "differs from the files")
    r.add_argument("files", nargs="*", help="only these Markdown files")
    r.set_defaults(run=_run)


def _run(args) -> int:
    differ = report(args.root, args.results, args.check, args.files)
    verb = "differ from" if args.check else "regenerated from"
    for f in differ:
        print(f"{_escaped(f)}: report blocks {verb} the results")
    return 1 if args.check and differ else 0
