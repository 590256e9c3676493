"""``ikgym bench``: every method on every scenario of the paper, in parallel, to a leaderboard."""

from __future__ import annotations

import os
import time
from concurrent.futures import as_completed
from importlib.metadata import version
from pathlib import Path

from tqdm.auto import tqdm

from ..fitting.files import output_folder
from ..robots import make_robot
from . import leaderboard, plots
from .executors import make_executor
from .methods import BASELINES, Method
from .rl.agents import discover
from .scenarios import run_scenario

ROBOT_CHOICES = ("planar3r", "puma560", "all")


def scenarios_for(robot: str) -> tuple[str, ...]:
    return ("ik", "cycle", "hold", "hold-pymunk") if robot == "planar3r" else ("ik", "cycle",
                                                                                "hold")


def agent_summary(method) -> dict:
    """What the leaderboard's meta records of an agent (its card without the bulky parts)."""
    keep = ("algo", "mode", "task", "seed", "timesteps", "agent_steps", "wall_time_s",
            "steps_per_second", "hyperparameters", "train_env_kwargs", "final_return",
            "ritz_return", "versions", "model_sha256")
    return {"path": method.path, **{k: method.card.get(k) for k in keep}}


def select_methods(names=None, agents_dir=None) -> list[Method]:
    """The requested methods by name (default: every baseline, and every agent found).

    ``agents_dir``: a folder of agents written by ``ikgym train`` (see
    :mod:`ikgym.benchmarks.rl.agents`); each complete agent in it becomes one more method, named
    ``<algo>-<mode>-<task>-s<seed>``, for the one robot it was trained on (agents of the same
    name for two robots are two methods, each scored on its own robot).
    """
    available = list(BASELINES.values())
    if agents_dir is not None:
        available += discover(agents_dir)
    if names is None:
        return available
    known = {m.name for m in available}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"unknown method(s) {', '.join(unknown)}; choose from "
                         f"{', '.join(dict.fromkeys(m.name for m in available))}")
    return [m for n in dict.fromkeys(names) for m in available if m.name == n]


def bench(robot: str = "all", method_names=None, quick: bool = False, out="results",
          workers: int | None = None, cycles: int | None = None, seed: int = 0,
          progress: bool = True, agents_dir=None, executor: str = "local",
          address: str | None = None) -> tuple[list[dict], dict]:
    """Run the scenarios, write leaderboard.{md,csv,json} and the figures to ``out``.

    Trained agents in ``agents_dir`` (default ``<out>/agents``) are methods like the others,
    each scored on the robot it was trained on; the leaderboard adds their mean and spread over
    seeds (:func:`ikgym.benchmarks.leaderboard.aggregate`). The (scenario, robot, method) units
    run on ``executor`` (:mod:`ikgym.benchmarks.executors`: ``local`` processes, or ``ray`` with
    ``address``).
    """
    if robot not in ROBOT_CHOICES:
        raise ValueError(f"unknown robot {robot!r}; choose one of {', '.join(ROBOT_CHOICES)}")
    agents_dir = Path(out) / "agents" if agents_dir is None else Path(agents_dir)
    chosen = select_methods(method_names, agents_dir)
    cycles = (2 if quick else 10) if cycles is None else cycles
    if int(cycles) != cycles or cycles < 1:
        raise ValueError(f"cycles must be a positive integer, got {cycles!r}")
    workers = workers or min(2, os.cpu_count() or 1)
    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    out = output_folder(out)
    robots = ("planar3r", "puma560") if robot == "all" else (robot,)
    t0 = time.perf_counter()
    tol = 1e-3 if quick else 1e-4
    units = [(r, m) for r in robots for m in chosen if m.robot in (None, r)]
    maps = {(r, m.name): m.ritz_map(make_robot(r), tol) for r, m in units}
    rows = {(r, m.name): {"robot": r, "method": m.name, "mode": m.mode, "seconds": 0.0,
                          **({"group": m.group, "seed": m.seed} if getattr(m, "group", "") else {})}
            for r, m in units}
    units = [(s, r, m) for r, m in units for s in scenarios_for(r)]
    traces, timing = {}, {}
    with make_executor(executor, workers, address) as pool:
        futures = {pool.submit(run_scenario, s, r, m, maps[(r, m.name)], quick, cycles, seed):
                   (s, r, m.name) for s, r, m in units}
        for fut in tqdm(as_completed(futures), total=len(futures), desc="ikgym bench",
                        disable=not progress):
            s, r, name = futures[fut]
            figures, trace = fut.result()
            rows[(r, name)].update(figures)
            rows[(r, name)]["seconds"] += trace.seconds
            timing[s] = timing.get(s, 0.0) + trace.seconds
            traces[(r, s, name)] = trace
    ranked = leaderboard.rank(list(rows.values()))
    meta = {"version": version("ikgym"), "seed": seed, "cycles": cycles, "quick": quick,
            "robots": list(robots), "methods": list(dict.fromkeys(m.name for m in chosen)),
            "agents": {f"{m.robot}/{m.name}": agent_summary(m) for m in chosen
                       if getattr(m, "card", None) and m.robot in robots},
            "workers": workers, "executor": executor,
            "seconds": time.perf_counter() - t0,
            "scenario_seconds": {k: round(v, 3) for k, v in timing.items()},
            "ritz_maps": {f"{r}/{n}": mp.to_dict() for (r, n), mp in maps.items() if mp}}
    leaderboard.write(out, ranked, meta)
    for r in robots:
        plots.figures(out, r, {(s, n): tr for (rr, s, n), tr in traces.items() if rr == r})
    return ranked, meta
