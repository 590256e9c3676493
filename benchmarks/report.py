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
    planner's compute, the amortised models' costs;
``heldout-summary``
    ``heldout.json``: each robot's model test set, the planner, ej-ritz, pinv, the constant
    amortised residual and every RL group;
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
``urdf-kernels``
    ``urdf_speed.json`` (``python -m ikgym.benchmarks.perf.urdf_speed --out``): the compiled
    kinematic tree's cost per configuration beside Pinocchio's and the numpy path's;
``agents``
    ``agents/*.json`` (the path agents' cards that ``studies.publish`` copies): per group of
    robot, algorithm, basis and rows (``--n-envs``), the seeds, decisions, wall time per
    seed and the final validation return (the learning curve's last point);
``soak``
    ``soak.json`` (``python -m ikgym.benchmarks.perf.soak``): one long episode per env id, its
    steps, episodes, non-finite values and resident memory;
``peers``
    ``peers.json`` (``python -m ikgym.benchmarks.studies.peers_results``): mink and pink beside
    pinv, dc and ej-ritz per robot, and the joint-limit study.

``--check`` writes nothing and exits 1 when a block differs from what the files give (the test
suite runs it). A block whose name is not one of :data:`BLOCKS` is an error; a file without
blocks, or without some of them, is fine.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from ..fitting.files import read_bounded, write_atomic


ROBOTS = ("planar3r", "puma560", "panda")
BLOCKS = (*(f"leaderboard-{r}" for r in ROBOTS), *(f"heldout-{r}" for r in ROBOTS),
          "heldout-summary", "speed", "core-speed", "fit-speed", "urdf-kernels", "agents",
          "peers", "soak", "amortized")
BLOCK = re.compile(r"<!-- report:(?P<name>[A-Za-z0-9_.-]+) -->\n(?P<body>.*?)"
                   r"<!-- /report:(?P=name) -->", re.S)
OPEN = re.compile(r"<!-- report:([^ ]*) -->")
MAX_BYTES = 1 << 28
#: the held-out table's columns (heldout.json rows)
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
AGENT_COLUMNS = ("robot", "algo", "basis", "n_envs", "seeds", "decisions", "wall_s_mean",
                 "wall_s_range", "final_return_mean", "final_return_sd", "final_return_range")
#: most agent cards the agents block reads
MAX_CARDS = 4096
SOAK_COLUMNS = ("id", "steps", "asked", "episodes", "terminated", "non_finite", "rss_warm_mb",
                "rss_growth_mb")
HELDOUT_COLUMNS = ("method", "seeds", "heldout_leakage", "ci95", "leakage_median",
                   "leakage_closed", "failure_rate", "heldout_drift_K", "planner_fraction",
                   "gain_median", "leaves_box", "fell_back", "vs_ritz", "pareto")


def load(results: Path, name: str) -> dict:
    file = results / name
    try:
        data = json.loads(read_bounded(file, MAX_BYTES, str(file)))
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as err:
        raise ValueError(f"{file} is not valid JSON ({err})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{file} must hold a JSON object")
    return data


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "*" if v else ""
    if isinstance(v, dict) and "difference" in v:
        return f"{v['difference']:+.3g} (p {v['p_bootstrap']:.2g})"
    if isinstance(v, list) and len(v) == 2:
        return f"[{_fmt(v[0])}, {_fmt(v[1])}]"
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.2e}"
    return str(v)


def table(columns, rows) -> list[str]:
    return ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns),
            *("| " + " | ".join(_fmt(r.get(c)) for c in columns) + " |" for r in rows)]


def heldout_block(results: Path, robot: str) -> str:
    data = load(results, "heldout.json").get(robot)
    if not isinstance(data, dict):
        raise ValueError(f"{results / 'heldout.json'} has no results for {robot}; run "
                         f"ikgym bench --robot {robot} --heldout N")
    meta = data["meta"]
    out = ["*Partial: the run was stopped after the sets below.*", ""] if meta.get("partial") \
        else []
    for name, s in data["sets"].items():
        plan = s["costs"].get("planner", {})
        out += [f"**{name} test set**: {s['paths']} paths "
                f"({', '.join(f'{k} {v}' for k, v in s['families'].items() if v)}), "
                f"{meta.get('cycles', 3)} cycles each. Planner: "
                f"{_fmt(plan.get('seconds_per_path'))} s "
                f"and {_fmt(plan.get('evaluations_per_path'))} surrogate evaluations per path, "
                f"optimum on the residual box for {_fmt(plan.get('on_box'))} of the paths.", "",
                *table(HELDOUT_COLUMNS, s["rows"]), ""]
    costs = next(iter(data["sets"].values()))["costs"]
    am = [(k, v) for k, v in costs.items() if k.startswith("amortized-")]
    if am:
        labels = meta.get("label_paths") or {
            "paths": len(data["labels"]["units"]),
            "seconds": sum(u["seconds"] for u in data["labels"]["units"])}
        out += [f"Amortised models: planner labels of {labels['paths']} training "
                f"paths took {_fmt(labels['seconds'])} s in all; training and "
                f"per-path inference:", "",
                *table(("model", "train_seconds", "infer_seconds_per_path"),
                       [{"model": k, **v} for k, v in am]), ""]
    agents = [(k, v) for k, v in costs.items() if "env_steps" in v]
    if agents:
        out += ["RL agents' training:", "",
                *table(("agent", "decisions", "env_steps", "wall_time_s"),
                       [{"agent": k, **v} for k, v in agents]), ""]
    return "\n".join(out)


#: the summary's rows: the references and the best-known amortised model; agent groups join them
SUMMARY_METHODS = ("planner", "ej-ritz", "pinv", "amortized-constant", "amortized-constant+guard")
SUMMARY_COLUMNS = ("robot", "method", "seeds", "heldout_leakage", "ci95", "leakage_median",
                   "failure_rate")


def heldout_summary(results: Path) -> str:
    """Each robot's model test set: the planner, ej-ritz, pinv, the constant amortised residual
    and every RL group (a row with seeds), as the README answers the study's question."""
    rows = []
    for robot, data in load(results, "heldout.json").items():
        if isinstance(data, dict) and "model" in data.get("sets", {}):
            rows += [{"robot": robot, **r} for r in data["sets"]["model"]["rows"]
                     if r["method"] in SUMMARY_METHODS or isinstance(r.get("seeds"), int)]
    return "\n".join(table(SUMMARY_COLUMNS, rows))


def leaderboard_block(results: Path, robot: str) -> str:
    from .leaderboard import markdown

    data = load(results, f"leaderboard-{robot}.json")
    rows = [r for r in data.get("rows", []) if r.get("robot") == robot]
    if not rows:
        raise ValueError(f"{results}/leaderboard-{robot}.json has no rows for {robot}")
    text = markdown(rows, data["meta"])
    return text[text.index(f"## {robot}"):].rstrip() + "\n"


def _rows(data: dict, key: str, file: Path) -> list[dict]:
    rows = data.get(key)
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise ValueError(f"{file} must hold a list of objects under {key!r}")
    return rows


def _met(rows: list[dict], measured: str, target: str) -> list[dict]:
    """The rows with ``met``: whether ``measured`` reaches ``target`` (blank without a target)."""
    def verdict(r):
        m, t = r.get(measured), r.get(target)
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (m, t)):
            return None
        return "met" if m >= t else "not met"
    return [{**r, "met": verdict(r)} for r in rows]


def speed_block(results: Path) -> str:
    data = load(results, "speed.json")
    if "single" in data:  # env_speed --targets: single envs, then vector envs
        file = results / "speed.json"
        single = _met(_rows(data, "single", file), "cpu_ratio", "target_ratio")
        vector = _met(_rows(data, "vector", file), "steps_per_s", "target_steps_per_s")
        return "\n".join([*table(SINGLE_COLUMNS, single), "",
                          *table(VECTOR_COLUMNS, vector)]) + "\n"
    columns, rows = data.get("columns"), data.get("rows")
    if not isinstance(columns, list) or not isinstance(rows, list):
        raise ValueError(f"{results / 'speed.json'} must hold columns and rows lists")
    return "\n".join(table(columns, rows)) + "\n"


def _results(results: Path, name: str) -> dict:
    """The ``results`` object of a perf script's file (``{"manifest", "results"}``)."""
    out = load(results, name).get("results")
    if not isinstance(out, dict):
        raise ValueError(f"{results / name} must hold a results object")
    return out


def _section(data: dict, key: str, file: Path) -> dict:
    out = data.get(key)
    if not isinstance(out, dict):
        raise ValueError(f"{file} must hold an object under {key!r}")
    return out


def core_speed_block(results: Path) -> str:
    data, file = _results(results, "core-speed.json"), results / "core-speed.json"
    out = []
    for key in ("models", "fits"):
        part = _section(data, key, file)
        columns = part.get("columns")
        if not isinstance(columns, list):
            raise ValueError(f"{file} must hold a columns list under {key!r}")
        out += [*table(columns, _rows(part, "rows", file)), ""]
    return "\n".join(out).rstrip() + "\n"


def fit_speed_block(results: Path) -> str:
    data, file = _results(results, "fit_speed.json"), results / "fit_speed.json"
    rows = []
    for command in data:
        for blas, r in _section(data, command, file).items():
            if not isinstance(r, dict):
                raise ValueError(f"{file} must hold an object under {command!r}: {blas!r}")
            rows.append({"command": f"`{command}`", "BLAS": blas, "wall_s": r.get("wall [s]"),
                         "fit_s": r.get("fit [s]"), "process_cpu_s": r.get("process cpu [s]"),
                         "rule": r.get("rule"), "points": r.get("points"),
                         "converged": "yes" if r.get("converged") else r.get("error", "no")})
    return "\n".join(table(FIT_SPEED_COLUMNS, rows)) + "\n"


def urdf_kernels_block(results: Path) -> str:
    file = results / "urdf_speed.json"
    kernels = _section(_results(results, "urdf_speed.json"), "kernel", file)
    rows = [{"arm, task": arm, **_section(kernels, arm, file)} for arm in kernels]
    return "\n".join(table(URDF_KERNEL_COLUMNS, rows)) + "\n"


def agents_block(results: Path) -> str:
    folder = results / "agents"
    cards = sorted(folder.glob("*.json"))[:MAX_CARDS + 1] if folder.is_dir() else []
    if not cards or len(cards) > MAX_CARDS:
        raise ValueError(f"{folder} must hold 1 to {MAX_CARDS} agent cards")
    groups: dict[tuple, list[dict]] = {}
    for file in cards:
        card = load(folder, file.name)
        curve = card.get("learning_curve")
        if not (isinstance(curve, list) and curve and isinstance(curve[-1], list)
                and len(curve[-1]) == 2):
            raise ValueError(f"{file} must hold a learning_curve of [decisions, return] pairs")
        key = tuple(card.get(k) for k in ("robot", "algo", "basis")) + (card.get("n_envs", 1),)
        groups.setdefault(key, []).append({"seed": card.get("seed"), "final": curve[-1][1],
                                           "wall": card.get("wall_time_s"),
                                           "decisions": card.get("decisions")})
    rows = []
    for (robot, algo, basis, n_envs), members in groups.items():
        final = np.array([m["final"] for m in members], dtype=float)
        wall = np.array([m["wall"] for m in members], dtype=float)
        rows.append({"robot": robot, "algo": algo, "basis": basis, "n_envs": n_envs,
                     "seeds": len(members),
                     "decisions": "/".join(map(str, sorted({m["decisions"] for m in members}))),
                     "wall_s_mean": float(wall.mean()),
                     "wall_s_range": [float(wall.min()), float(wall.max())],
                     "final_return_mean": float(final.mean()),
                     "final_return_sd": float(final.std(ddof=1)) if len(final) > 1 else None,
                     "final_return_range": [float(final.min()), float(final.max())]})
    return "\n".join(table(AGENT_COLUMNS, rows)) + "\n"


def peers_block(results: Path) -> str:
    file = results / "peers.json"
    data = load(results, "peers.json")
    rows, bench = _rows(data, "rows", file), data.get("bench", {})
    out: list[str] = []
    for robot in dict.fromkeys(r.get("robot") for r in rows):
        cycles = bench.get(robot, {}).get("cycles") if isinstance(bench, dict) else None
        out += [f"**{robot}** (K = {_fmt(cycles)})", "",
                *table(PEERS_COLUMNS, [r for r in rows if r.get("robot") == robot]), ""]
    limits = data.get("limits")
    if isinstance(limits, dict):
        out += [f"**limits** ({limits.get('robot')}, {limits.get('joint')} limited to "
                f"{_fmt(limits.get('limits'))} rad instead of {_fmt(limits.get('urdf_limits'))})",
                "", *table(LIMITS_COLUMNS, _rows(limits, "rows", file))]
    return "\n".join(out).rstrip() + "\n"


def render(name: str, results: Path) -> str:
    if name not in BLOCKS:
        raise ValueError(f"unknown report block {name!r}; known: {', '.join(BLOCKS)}")
    kind, _, robot = name.partition("-")
    if name == "heldout-summary":
        body = heldout_summary(results)
    elif kind == "heldout":
        body = heldout_block(results, robot)
    elif kind == "leaderboard":
        body = leaderboard_block(results, robot)
    elif name == "peers":
        body = peers_block(results)
    elif name == "core-speed":
        body = core_speed_block(results)
    elif name == "fit-speed":
        body = fit_speed_block(results)
    elif name == "urdf-kernels":
        body = urdf_kernels_block(results)
    elif name == "agents":
        body = agents_block(results)
    elif name == "soak":
        body = "\n".join(table(SOAK_COLUMNS, _rows(load(results, "soak.json"), "rows",
                                                  results / "soak.json"))) + "\n"
    elif name == "amortized":
        body = "\n".join(table(AMORTIZED_COLUMNS, _rows(
            load(results, "amortized-study.json"), "rows", results / "amortized-study.json")))
    else:
        body = speed_block(results)
    return body if body.endswith("\n") else body + "\n"


def regenerate(text: str, results: Path, where: str = "") -> str:
    """``text`` with every block rewritten; ValueError on an unknown or unclosed block."""
    names = OPEN.findall(text)
    closed = [m["name"] for m in BLOCK.finditer(text)]
    for n in names:
        if n not in BLOCKS:
            raise ValueError(f"{where}: unknown report block {n!r}; known: {', '.join(BLOCKS)}")
    if sorted(names) != sorted(closed):
        raise ValueError(f"{where}: a report block is not closed (<!-- /report:NAME -->)")
    cache: dict[str, str] = {}

    def body(m):
        name = m["name"]
        if name not in cache:
            cache[name] = render(name, results)
        return f"<!-- report:{name} -->\n{cache[name]}<!-- /report:{name} -->"
    return BLOCK.sub(body, text)


def markdown_files(root: Path) -> list[Path]:
    files = [root / "README.md"] if (root / "README.md").is_file() else []
    docs = root / "docs"
    return files + (sorted(p for p in docs.rglob("*.md") if p.is_file()) if docs.is_dir()
                    else [])


def report(root=".", results=None, check: bool = False, files=None) -> list[str]:
    """Regenerate (or with ``check`` compare) the blocks; returns the files that differ."""
    root = Path(root)
    results = Path(results) if results else root / "docs" / "results"
    differ = []
    for f in [Path(x) for x in files] if files else markdown_files(root):
        text = f.read_text()
        new = regenerate(text, results, str(f))
        if new != text:
            differ.append(str(f))
            if not check:
                write_atomic(f, new)
    return differ


def add_command(sub) -> None:
    r = sub.add_parser("report", help="regenerate the report blocks of README.md and docs/ "
                       "from docs/results/")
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
        print(f"{f}: report blocks {verb} the results")
    return 1 if args.check and differ else 0
