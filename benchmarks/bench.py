"""``ikgym bench``: every method on every scenario of the paper, in parallel, to a leaderboard."""

from __future__ import annotations

import sys
import time
from concurrent.futures import as_completed
from concurrent.futures.process import BrokenProcessPool
from importlib.metadata import version
from pathlib import Path

from tqdm.auto import tqdm

from ..envs.config import Scenario
from ..envs.warmup import compile_missing, entries_for
from ..fitting.files import InterruptedAfterWriting, folder_lock, output_folder, stage_set
from ..robots import make_robot, positive_int
from ..robots.validation import positive, printable
from . import leaderboard, plots
from .executors import make_executor
from .methods import Method
from .pool import check_workers, deferred_sigint, raise_received, run_units
from .protocol.registry import builtin_rows, plugin_rows, run_unit, spec_row
from .protocol.results import Results, results_name
from .protocol.runner import MAX_TIME_LIMIT, TIME_LIMIT
from .protocol.suites import SUITES
from .rl.agents import AgentMethod, scan
from .scenarios import scenarios_for

ROBOT_CHOICES = ("planar3r", "puma560", "panda", "panda-mjcf", "all")  # "all": the paper's two
#: most closed cycles K one bench may ask for (one cycle of the 3R is ~0.3 s per method)
MAX_CYCLES = 1000


def agent_summary(method) -> dict:
    """What the leaderboard's meta records of an agent (its card without the bulky parts)."""
    keep = ("algo", "mode", "task", "seed", "run", "timesteps", "agent_steps", "wall_time_s",
            "steps_per_second", "hyperparameters", "train_env_kwargs", "final_return",
            "ritz_return", "versions", "weights_sha256")
    return {"path": method.path, **{k: method.card.get(k) for k in keep}}


def select_methods(names=None, agents_dir=None, skipped: dict | None = None,
                   specs=()) -> list[Method]:
    """The requested methods by name (default: every built-in row, every installed plugin's
    (entry-point group ``ikgym.methods``) and every agent found), then the protocol methods
    named by ``specs`` ("module:attribute", :func:`~.protocol.registry.spec_row`).

    ``agents_dir``: a folder of agents written by ``ikgym train`` (see
    :mod:`ikgym.benchmarks.rl.agents`); each complete agent in it becomes one more method, named
    ``<algo>-<mode>-<task>-s<seed>``, for the one robot it was trained on (agents of the same
    name for two robots are two methods, each scored on its own robot). Folders that are not
    complete agents are recorded in ``skipped`` ({folder: reason}), or warned about.
    """
    available = builtin_rows() + plugin_rows()
    given = [spec_row(spec) for spec in dict.fromkeys(specs)]
    taken = {m.name for m in available}
    for row in given:
        if row.name in taken:
            raise ValueError(f"--method {row.spec}: its name {row.name!r} is taken by another "
                             f"method; give the method another name")
        taken.add(row.name)
    if agents_dir is not None:
        if skipped is None:
            from .rl.agents import discover

            available += discover(agents_dir)
        else:
            found, why = scan(agents_dir)
            available += found
            skipped.update(why)
    if names is None:
        return (available if not given else []) + given
    names = list(names)
    if not names or any(not str(n).strip() for n in names):
        raise ValueError(f"--methods has an empty name ({printable(','.join(map(str, names)))});"
                         f" give comma-separated names, e.g. pinv,dc,ej-ritz")
    known = {m.name for m in available}
    unknown = list(dict.fromkeys(n for n in names if n not in known))
    if unknown:  # the names echoed escaped (a terminal escape in them is shown, not run)
        raise ValueError(f"unknown method(s) {printable(', '.join(map(str, unknown)))}; choose "
                         f"from {', '.join(dict.fromkeys(m.name for m in available))}")
    return [m for n in dict.fromkeys(names) for m in available if m.name == n] + given


def _run_units(units, maps, quick, cycles, seed, workers, progress, executor="local",
               address=None, limit=TIME_LIMIT, rest=0.0):
    """Every (scenario, robot, method) unit in the pool: {unit: (figures, trace)}, and
    {agent path: why it failed} for agents that could not be scored (their units dropped)."""
    results, failed = {}, {}
    pool = make_executor(executor, workers, address)
    try:
        futures = {pool.submit(run_unit, s, r, m, maps[(r, m.name)], quick, cycles, seed,
                               limit, rest): (s, r, m) for s, r, m in units}
        for fut in tqdm(as_completed(futures), total=len(futures), desc="ikgym bench",
                        disable=not progress):
            s, r, m = futures[fut]
            raise_received()
            try:
                results[(s, r, m.name)] = fut.result()
            except BrokenProcessPool:
                raise
            except Exception as err:  # an agent that does not load or does not fit its env
                if not isinstance(m, AgentMethod):
                    raise
                failed[m.path] = (str(err) if isinstance(err, ValueError)
                                  else f"{type(err).__name__}: {err}")
    except BrokenProcessPool:
        pool.stop()
        raise OSError("a bench worker process died (killed, or out of memory); nothing "
                      "written: rerun, with fewer --workers if memory is short") from None
    except BaseException:
        pool.stop()
        raise
    pool.close()
    return results, failed


def bench(robot: str = "all", method_names=None, quick: bool = False, out="results",
          workers: int | None = None, cycles: int | None = None, seed: int = 0,
          progress: bool | None = None, agents_dir=None, force_workers: bool = False,
          executor: str = "local", address: str | None = None, heldout: int = 0,
          paths_dir=None, method_specs=(), time_limit: float = TIME_LIMIT,
          rest: float = 0.0) -> tuple[list[dict], dict]:
    """Run the scenarios, write leaderboard.{md,csv,json} and the figures to ``out``
    (``<out>/panda`` for ``robot="panda"``: the Panda's leaderboard never replaces the 3R/PUMA
    one).

    Trained agents in ``agents_dir`` (default ``<out>/agents``; an explicit folder must exist)
    are methods like the others, each scored on the robot it was trained on; the leaderboard
    adds their mean and spread over seeds (:func:`ikgym.benchmarks.leaderboard.aggregate`) and
    lists the agent folders it skipped, with why (``meta["skipped_agents"]``).

    Nothing is written unless the run scored something (a run that matches no method is a
    ValueError); the files are written as one set at the end, under a lock on ``out`` (a second
    bench on the same folder is refused, naming the run that holds it): into a new folder that
    one rename then makes current (:func:`ikgym.fitting.files.stage_set`), so a run killed, out
    of disk or interrupted leaves the previous set whole. Ctrl-C stops the workers at once.
    The (scenario, robot, method) units run on ``executor``
    (:mod:`ikgym.benchmarks.executors`: ``local`` processes, or ``ray`` with ``address``).

    ``heldout``: also score every method that runs on closed paths on that many held-out paths
    (:mod:`ikgym.benchmarks.rl.heldout`, with the path agents in ``paths_dir``, default
    ``<out>/paths``), adding the columns ``heldout_leakage``, ``heldout_drift_K`` and
    ``planner_fraction`` (and rows for the methods that exist only there); ``heldout.json`` and
    ``.md`` are written with the leaderboard. 0 (default): not scored. The held-out scores
    always use the full run's Ritz fits (tol 1e-4, also with ``quick``) and K = 3 cycles.

    ``progress``: progress bars on stderr; None (default): only when stderr is a terminal (a log
    or a pipe gets none), as ``ikgym heldout`` and ``train`` decide.

    ``method_specs``: protocol methods named "module:attribute" (``--method``), scored beside
    (or, without ``method_names``, instead of) the built-in rows; each run of one that passes
    ``time_limit`` seconds is a failure with that reason. Every entered method (``--method``
    or a plugin's) also gets a results file of its suite (``paper-v1``, or ``paper-quick-v1``
    with ``quick``; none where ``cycles`` makes the run another):
    ``<out>/<method>.<suite>.<robot>.json`` (:class:`~.protocol.results.Results`, for
    ``ikgym compare``).

    ``rest``: seconds the cycle holds A after its K cycles (0, one or two legs of 2 s), which
    adds ``repeatability_drift_rest`` (:func:`~.scenarios.metrics`: lag or drift).
    """
    if robot not in ROBOT_CHOICES:
        raise ValueError(f"unknown robot {printable(robot)}; choose one of "
                         f"{', '.join(ROBOT_CHOICES)}")
    if robot == "panda":  # its own leaderboard: never over the paper's 3R/PUMA one
        out = Path(out) / "panda"
    if progress is None:
        progress = sys.stderr.isatty()
    seed = positive_int(seed, "seed", minimum=0, maximum=2**32 - 1)
    cycles = (2 if quick else 10) if cycles is None else cycles
    cycles = positive_int(cycles, "cycles", maximum=MAX_CYCLES)
    workers = check_workers(workers, force_workers)
    if agents_dir is None:
        agents_dir = Path(out) / "agents"
    else:
        if str(agents_dir).strip() == "" or not Path(agents_dir).is_dir():
            raise ValueError(f"--agents {printable(agents_dir)} is not a folder; give the folder "
                             f"ikgym train wrote (default <out>/agents)")
        agents_dir = Path(agents_dir)
    skipped: dict[str, str] = {}
    chosen = select_methods(method_names, agents_dir, skipped, method_specs)
    time_limit = positive(time_limit, "time_limit", MAX_TIME_LIMIT)
    rest = Scenario(rest=rest).rest
    robots = ("planar3r", "puma560") if robot == "all" else (robot,)
    units = [(r, m) for r in robots for m in chosen
             if m.robot in (None, r) and r in getattr(m, "robots", (r,))]
    if not units:
        raise ValueError(f"no method to run on {', '.join(robots)}: "
                         f"{', '.join(m.name for m in chosen)} "
                         f"{'is' if len(chosen) == 1 else 'are'} for other robots; pick "
                         f"methods for this robot or another --robot")
    if heldout:
        from .rl.heldout import MAX_TEST_PATHS, ROBOTS

        heldout = positive_int(heldout, "heldout", maximum=MAX_TEST_PATHS)
        if not set(robots) <= set(ROBOTS):
            raise ValueError(f"--heldout scores closed paths of {', '.join(ROBOTS)}; drop it "
                             f"for --robot {robot}")
    paths_dir = Path(out) / "paths" if paths_dir is None else Path(paths_dir)
    out = output_folder(out)
    with folder_lock(out, "ikgym bench"):
        return _bench(out, robots, chosen, units, skipped, quick, workers, cycles, seed,
                      progress, executor, address, heldout, paths_dir, time_limit, rest)


def _bench(out, robots, chosen, units, skipped, quick, workers, cycles, seed, progress,
           executor="local", address=None, heldout=0, paths_dir=None,
           time_limit=TIME_LIMIT, rest=0.0):
    t0 = time.perf_counter()
    tol = 1e-3 if quick else 1e-4
    maps = {(r, m.name): m.ritz_map(make_robot(r), tol) for r, m in units}
    units = [(s, r, m) for r, m in units for s in scenarios_for(r)
             if s in (getattr(m, "scenarios", None) or (s,))]
    # here, once, not by every worker side by side; the kernels of these robots' families only
    compiled = compile_missing(entries_for(robots))
    for name, seconds in compiled.items():
        print(f"ikgym bench: compiled the numba kernel {name} in {seconds:.1f} s (once; cached "
              f"for every later run)", file=sys.stderr, flush=True)
    results, failed = _run_units(units, maps, quick, cycles, seed, workers, progress,
                                 executor, address, time_limit, rest)
    skipped.update(failed)
    scored = [u for u in units if not (isinstance(u[2], AgentMethod) and u[2].path in failed)]
    if not scored:
        raise ValueError("nothing was scored: every method failed ("
                         + "; ".join(f"{k}: {v}" for k, v in failed.items()) + ")")
    rows: dict[tuple, dict] = {}
    traces: dict[tuple, object] = {}
    timing: dict[str, float] = {}
    for s, r, m in scored:
        row = rows.setdefault((r, m.name), {
            "robot": r, "method": m.name, "mode": m.mode, "seconds": 0.0,
            **({"group": m.group, "seed": m.seed} if getattr(m, "group", "") else {})})
        figures, trace = results[(s, r, m.name)]
        row.update(figures)
        if trace is None:  # a method that does not apply, or failed before its first step
            continue
        row["seconds"] += trace.seconds
        timing[s] = timing.get(s, 0.0) + trace.seconds
        traces[(r, s, m.name)] = trace
    ranked = leaderboard.rank(list(rows.values()))
    kept = [m for m in chosen if not isinstance(m, AgentMethod) or m.path not in failed]
    meta = {"version": version("ikgym"), "seed": seed, "cycles": cycles, "quick": quick,
            "rest_s": rest,
            "robots": list(robots), "methods": list(dict.fromkeys(m.name for m in kept)),
            "agents": {f"{m.robot}/{m.name}": agent_summary(m) for m in kept
                       if getattr(m, "card", None) and m.robot in robots},
            "skipped_agents": skipped,
            "compile_seconds": {k: round(v, 1) for k, v in compiled.items()},
            "workers": workers, "executor": executor,
            "seconds": time.perf_counter() - t0,
            "scenario_seconds": {k: round(v, 3) for k, v in timing.items()},
            "ritz_maps": {f"{r}/{n}": mp.to_dict() for (r, n), mp in maps.items()
                          if mp and n in {m.name for m in kept}}}
    files: dict[str, str | bytes] = {}
    if heldout:
        from .rl import heldout as held

        results = held.read_results(out, skipped)
        for r in robots:
            rows_r, meta_r, results = held.score(r, paths_dir, out, heldout, executor=executor,
                                                 workers=workers, address=address,
                                                 progress=progress, results=results,
                                                 skipped=skipped)
            ranked = leaderboard.join_heldout(ranked, r, rows_r, meta_r)
        files.update(held.files(results))
        meta["heldout"] = {r: {k: results[r]["meta"][k] for k in
                               ("paths", "cycles", "test_set", "seconds")}
                           for r in robots}
        meta["seconds"] = time.perf_counter() - t0
    files.update(leaderboard.files(ranked, meta))
    files.update(entered_results(chosen, results, robots, quick, cycles, meta, time_limit))
    for r in robots:
        files.update(plots.render(r, {(s, n): tr for (rr, s, n), tr in traces.items()
                                      if rr == r}))
    staged = stage_set(out, files)  # interrupted or out of disk here: nothing visible changed
    with deferred_sigint(InterruptedAfterWriting):  # one rename switches the whole set
        staged.commit()
    return ranked, meta


def entered_results(chosen, results: dict, robots, quick: bool, cycles: int, meta: dict,
                    time_limit: float) -> dict[str, str | bytes]:
    """{file: text} of a results file per entered method (a protocol row that is no built-in
    peer) and robot, where the run is a suite's (``paper-v1`` or ``paper-quick-v1``)."""
    suite = next((s for s in SUITES.values() if s.kind == "scenarios" and not meta["rest_s"]
                  and (s.quick, s.cycles) == (quick, cycles)), None)
    entered = [m for m in chosen if m.spec]
    if suite is None or not entered:
        return {}
    files: dict[str, str | bytes] = {}
    for r in robots:
        for m in entered:
            units = {s: figures for (s, rr, n), (figures, _) in results.items()
                     if rr == r and n == m.name}
            if not units:
                continue
            summary = {k: v for figures in units.values() for k, v in figures.items()}
            info = {"suite": suite.to_dict(), "spec": m.spec, "time_limit_s": time_limit,
                    "version": meta["version"], "seed": meta["seed"]}
            text = Results(m.name, suite.id, r, units, summary, info).to_json()
            files[results_name(m.name, suite.id, r)] = text
    return files


def bench_paths(suite: str = "heldout-v1", robot: str = "planar3r", method_names=None,
                out="results", workers: int | None = None, method_specs=(),
                paths: int | None = None, time_limit: float = TIME_LIMIT,
                progress: bool | None = None, force_workers: bool = False,
                executor: str = "local", address: str | None = None) -> list[Results]:
    """Score methods (``method_specs``, and the built-in, plugin or peer names in
    ``method_names``) on a held-out suite, every (method, path) unit in the pool; write
    ``<out>/<method>.<suite>.<robot>.json`` for each, as one set under the folder's lock. A
    built-in inverse's units are the held-out study's ``fixed`` units (the same run)."""
    from .protocol.endpoints import path_summary
    from .protocol.registry import run_path_unit
    from .protocol.suites import get_suite

    s = get_suite(suite)
    if s.kind != "paths":
        raise ValueError(f"{suite} is a suite of the paper's scenarios: run it with --quick or "
                         f"without --suite")
    robots = s.robots if robot == "all" else (robot,)
    for r in robots:
        if r not in s.robots:
            raise ValueError(f"{suite} has paths for {', '.join(s.robots)}, not {printable(r)}")
    count = None if paths is None else positive_int(paths, "paths", maximum=4096)
    time_limit = positive(time_limit, "time_limit", MAX_TIME_LIMIT)
    if progress is None:
        progress = sys.stderr.isatty()
    workers = check_workers(workers, force_workers)
    if not method_names and not method_specs:
        raise ValueError(f"name the methods to score on {suite}: --method module:attribute "
                         f"and/or --methods (built-in, plugin or peer names)")
    rows = select_methods(method_names or None, None, None, method_specs)
    t0 = time.perf_counter()
    sets = {(r, t.name): [p.to_dict() for p in t.paths(r)[:count]] for r in robots
            for t in s.sets}
    maps = {(r, m.name): m.ritz_map(make_robot(r), 1e-4) for r in robots for m in rows}
    jobs = [(m, r, name, i, p) for m in rows for (r, name), ps in sets.items()
            for i, p in enumerate(ps) if r in (getattr(m, "robots", None) or (r,))]
    out = output_folder(out)
    with folder_lock(out, "ikgym bench"):
        with make_executor(executor, workers, address) as runner:
            done = run_units(runner, [(run_path_unit, (m, r, p, s.cycles, maps[(r, m.name)],
                                                       time_limit))
                                      for m, r, _, _, p in jobs], progress, f"ikgym {suite}")
        found = {(m.name, r, name, i): unit for (m, r, name, i, _), unit
                 in zip(jobs, done, strict=True)}
        made: list[Results] = []
        files: dict[str, str | bytes] = {}
        for m in rows:
            for r in robots:
                units = {name: [found[(m.name, r, name, i)] for i in range(len(ps))]
                         for (rr, name), ps in sets.items() if rr == r
                         and (m.name, r, name, 0) in found}
                if not units:
                    continue
                info = {"suite": s.to_dict(), "spec": m.spec or None, "paths": paths,
                        "time_limit_s": time_limit, "version": version("ikgym"),
                        "seconds": round(time.perf_counter() - t0, 1)}
                res = Results(m.name, s.id, r, units,
                              {k: path_summary(u) for k, u in units.items()}, info)
                files[results_name(m.name, s.id, r)] = res.to_json()
                made.append(res)
        staged = stage_set(out, files)
        with deferred_sigint(InterruptedAfterWriting):
            staged.commit()
    return made
