"""Path agents trained at other budgets, scored beside the published ones.

``python -m ikgym.benchmarks.studies.rl_budget --agents FOLDER [--agents FOLDER ...] --out FILE
[--robot planar3r[,puma560]]`` scores every path agent of each ``--robot`` in each folder
(written by ``ikgym train-paths``; :func:`~..rl.generalize.scan`) on the published model test
set with ``ikgym heldout``'s scoring (:func:`~..rl.heldout.score_rows`), groups the agents by
algorithm, basis and budget (``<algo>-<basis>@<decisions>``) and summarises each group as the
study does (:func:`~..rl.heldout.summarise`: the robot's guard margin and the published units
of the fallbacks and the planner). Each row carries the group's seeds, decisions, env steps
and training wall time summed over its seeds (the cards'); the published 1024-decision groups
of ``heldout.json`` join as they are, their compute from the set's ``costs``. ``--plant``
scores on the robot's mismatch plant against ``heldout-mismatch.json`` instead (agents
trained on the model and agents trained on the plant, ``ikgym train-paths --plant``, named
``...@<decisions>-plant``; ``--reward metric`` groups ``...-metric``). The label sweep's
figure (:mod:`.label_sweep`) draws these rows as the RL points.
"""

from __future__ import annotations

import argparse
import json
import re
import time
from dataclasses import replace
from pathlib import Path

from ...fitting.files import write_atomic
from ..executors import make_executor
from ..paths.closed import load_paths
from ..pool import run_units
from ..protocol import statistics
from ..provenance import command_line, commit, machine
from ..rl import heldout as H

PUBLISHED = Path(__file__).resolve().parents[2] / "docs" / "results"
ROBOTS = ("planar3r", "puma560")  #: the robots with path agents
FIGURES = ("failure_rate", "failure_ci95", "leakage_median", "median_ci95", "leakage_closed",
           "vs_ritz", "vs_planner", "vs_best_amortized", "fell_back")


def budget(card: dict) -> str:
    """An agent's budget in its name: its decisions, ``-plant`` if it learned on the plant
    (``ikgym train-paths --plant``) and ``-metric`` if its reward was the held-out score
    (``--reward metric``)."""
    return (f"{card['decisions']}{'-plant' if card.get('plant') else ''}"
            f"{'-metric' if card.get('reward') == 'metric' else ''}")


def compute_of(cards: list[dict]) -> dict:
    """A group's training compute from its seeds' cards, and its convergence on the validation
    paths where the cards hold their learning curves: the mean over seeds of the last
    evaluation's validation return and of its change from the one before (in the group's own
    reward: the cycle return or the test's score)."""
    out = {"seeds": len(cards), "decisions": cards[0]["decisions"],
           "env_steps": sum(c["env_steps"] for c in cards),
           "wall_time_s": round(sum(c["wall_time_s"] for c in cards), 2)}
    curves = [c.get("learning_curve") or [] for c in cards]
    if all(len(curve) >= 2 for curve in curves):
        out["validation_final"] = sum(c[-1][1] for c in curves) / len(curves)
        out["validation_change"] = sum(c[-1][1] - c[-2][1] for c in curves) / len(curves)
    return out


def published_rows(robot: str, against: Path) -> list[dict]:
    """The published RL groups of the model set, with their agents' compute (the set's
    ``costs``, from their cards)."""
    model = json.loads((against / "heldout.json").read_text())[robot]["sets"]["model"]
    out = []
    for row in model["rows"]:
        if isinstance(row.get("seeds"), int) and row["method"].endswith("+guard"):
            group = row["method"].removesuffix("+guard")
            cards = [c for name, c in sorted(model["costs"].items())
                     if re.fullmatch(re.escape(group) + r"-s\d+", name)]
            raw = next(r for r in model["rows"] if r["method"] == group)
            for r in (raw, row):
                out.append({"method": r["method"], "published": True, **compute_of(cards),
                            **{k: r.get(k) for k in FIGURES}})
    return out


def study(robot: str, folders: list[Path], against: Path, workers: int, progress: bool,
          plant: str | None = None) -> dict:
    t0 = time.perf_counter()
    name = "heldout.json" if plant is None else "heldout-mismatch.json"
    published = json.loads((against / name).read_text())[robot]
    if published["meta"].get("plant") != plant:
        raise ValueError(f"{against / name} holds the plant {published['meta'].get('plant')!r}, "
                         f"not {plant!r}")
    model_set = published["sets"]["model"]
    paths = [p.to_dict() for p in load_paths(against / model_set["test_set"], robot)]
    # a seed's name is unique within a budget and a training plant only
    agents = [replace(m, name=f"{m.name}@{budget(m.agent.card)}")
              for f in folders for m in H.agent_methods(f, robot, {}) if m.agent is not None]
    if len({m.name for m in agents}) < len(agents):
        raise ValueError("two agents of one algorithm, basis, seed and budget: give each "
                         "budget's agents once")
    if not agents:
        raise ValueError(f"no {robot} path agent in {', '.join(map(str, folders))}")
    with make_executor("local", workers) as runner:
        units = run_units(runner, [(H.score_rows, (robot, m, paths, published["meta"]["cycles"],
                                                   None, plant)) for m in agents],
                          progress, f"agents {robot}")
    groups: dict[str, list] = {}
    for m in agents:
        assert m.agent is not None
        groups.setdefault(f"{m.group}@{budget(m.agent.card)}", []).append(m)
    kept = {n: model_set["per_path"][n] for n in (*H.FALLBACKS, "planner",
                                                   H.BEST_AMORTIZED[robot].removesuffix("+guard"))}
    per_path = {**kept, **{m.name: u for m, u in zip(agents, units, strict=True)}}
    named = [H.Named(k) for k in kept] + [H.Named(m.name, g) for g, ms in groups.items()
                                          for m in ms]
    rows = {r["method"]: r for r in H.summarise(
        per_path, named, statistics.path_replicates(len(paths)), H.GUARD_MARGIN[robot],
        H.BEST_AMORTIZED[robot])}
    out = []
    for g, ms in groups.items():
        compute = compute_of([m.agent.card for m in ms if m.agent is not None])
        for name in (g, g + "+guard"):
            out.append({"method": name, "published": False, **compute,
                        **{k: rows[name].get(k) for k in FIGURES}})
    return {"test_set_sha256": model_set["test_set_sha256"], "plant": plant,
            "rows": (published_rows(robot, against) if plant is None else []) + out,
            "agents": {m.name: {"group": g, "weights_sha256": m.agent.card["weights_sha256"]}
                       for g, ms in groups.items() for m in ms if m.agent is not None},
            "seconds": round(time.perf_counter() - t0, 2)}


def _robots(text: str) -> list[str]:
    robots = list(dict.fromkeys(text.split(",")))
    if not robots or any(r not in ROBOTS for r in robots):
        raise argparse.ArgumentTypeError(f"robots are {', '.join(ROBOTS)} (comma separated), "
                                         f"not {text[:40]!r}")
    return robots


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--agents", action="append", required=True,
                   help="a folder of ikgym train-paths (repeat)")
    p.add_argument("--out", required=True, help="the JSON file to write")
    p.add_argument("--robot", default="planar3r", type=_robots,
                   help="planar3r (default), puma560 or planar3r,puma560: each robot's agents "
                   "of the folders, one entry per robot in --out")
    p.add_argument("--plant", action="store_true",
                   help="score on the robot's mismatch plant, against heldout-mismatch.json")
    p.add_argument("--against", default=str(PUBLISHED))
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    command = command_line("ikgym.benchmarks.studies.rl_budget", argv)
    made = commit()
    try:
        found = {robot: study(robot, [Path(f) for f in args.agents], Path(args.against),
                              args.workers, not args.no_progress,
                              f"{robot}-mismatch" if args.plant else None)
                 for robot in args.robot}
    except ValueError as err:
        p.error(str(err))
    write_atomic(Path(args.out), json.dumps({"command": command, "commit": made,
                                             "machine": machine(), **found},
                                            indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
