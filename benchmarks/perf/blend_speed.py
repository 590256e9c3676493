"""The EJ/DC blend on the compiled engine, beside the numpy engine it ran on before the kernels
took blends (``kernel="numpy"``: one path env per row, numpy's arithmetic), in one run.

- Held-out rows: seconds per (blend-alpha, test path) unit of :func:`~..rl.heldout.score_rows`
  (the rows of one vector env, compiled) against the same rows on the numpy engine (what
  :func:`~..paths.batch.run_rows` did with a blend: one env per row), and the ``ej-ritz``
  baseline's rows beside them; the two engines' figures compared per unit, and the numpy
  engine against itself with every q0 moved by :data:`NUDGE` rad (how far rounding alone
  carries a blend's run).
- Env steps/s of the (dc, ej) blend beside the ej env: single envs (unwrapped, zero action,
  resets included, CPU-time rates beside wall time) and native vector envs.

Run: ``python -m ikgym.benchmarks.perf.blend_speed --out docs/results/blend-speed.json``
(``--paths 16`` test paths of each robot's model set, ``--quick`` for a smoke run).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import ikgym.envs  # noqa: F401 (registers the ids)

from ...fitting.files import write_atomic
from ...robots import make_robot
from ..methods import BASELINES
from ..paths.batch import Row, run_rows
from ..paths.closed import load_paths
from ..provenance import command_line, provenance
from ..rl.blend import BLEND, blend_kwargs
from ..rl.generalize import FIT_TOL
from ..rl.heldout import BLENDS, CYCLES, HeldoutMethod, leakage_differences, score_rows
from .env_speed import _rates, compile_first, native, vector_rates

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results"
ROBOTS = ("planar3r", "puma560")
#: (env id, single-env steps timed, vector sizes)
ENVS = (("ikgym/Planar3R-v0", 2000, (1024, 4096)), ("ikgym/Puma560-v0", 2000, (1024,)),
        ("ikgym/Planar3R-Dynamics-v0", 500, (1024,)))
#: rad added to every joint of q0 for the numpy engine's second run
NUDGE = 1e-13


def _agreement(a: list[dict], b: list[dict]) -> dict:
    """How far the leakage of units ``a`` is from that of ``b``, unit by unit."""
    rel = leakage_differences(a, b)
    same = [x["singular"] == y["singular"] and x["cycles"] == y["cycles"]
            for x, y in zip(a, b, strict=True)]
    return {"leakage_max_relative_difference": float(np.max(rel)),
            "units_within_1e-9": int(np.sum(rel <= 1e-9)),
            "units_same_cycles_and_stop": int(sum(same))}


def heldout_rows(robot: str, count: int, cycles: int) -> dict:
    """Seconds per unit of each blend's rows, compiled and on the numpy engine, and of the
    ej-ritz rows; the largest relative leakage difference and how many units agree."""
    paths = load_paths(RESULTS / f"heldout_paths_{robot}.json", robot)[:count]
    dicts = [p.to_dict() for p in paths]
    out: dict = {"paths": len(dicts), "cycles": cycles}
    ritz = BASELINES["ej-ritz"].ritz_map(make_robot(robot), FIT_TOL)
    assert ritz is not None  # ej-ritz has a map
    ej_ritz = HeldoutMethod("ej-ritz", ritz=ritz.to_dict())
    score_rows(robot, ej_ritz, dicts[:1], 1)  # loads the kernels: not timed
    t = time.perf_counter()
    score_rows(robot, ej_ritz, dicts, cycles)
    out["ej-ritz"] = {"compiled_seconds_per_unit": (time.perf_counter() - t) / len(dicts)}
    for alpha in BLENDS:
        method = HeldoutMethod(f"blend-{alpha:g}", "blend", "blend", alpha=alpha)
        t = time.perf_counter()
        compiled = score_rows(robot, method, dicts, cycles)
        t_compiled = time.perf_counter() - t
        action = np.array([2 * alpha - 1])
        t = time.perf_counter()
        numpy = run_rows(robot, [Row(p, action=action) for p in paths], cycles,
                         kernel="numpy", **blend_kwargs())
        t_numpy = time.perf_counter() - t
        moved = [replace(p, q0=tuple(np.add(p.q0, NUDGE).tolist())) for p in paths]
        nudged = run_rows(robot, [Row(p, action=action) for p in moved], cycles,
                          kernel="numpy", **blend_kwargs())
        out[method.name] = {
            "compiled_seconds_per_unit": t_compiled / len(dicts),
            "numpy_seconds_per_unit": t_numpy / len(dicts),
            "speedup": t_numpy / t_compiled,
            **_agreement(compiled, numpy),
            "numpy_nudged": _agreement(nudged, numpy),
            "mean_leakage": {name: float(np.mean([u["leakage"] for u in units]))
                             for name, units in (("compiled", compiled), ("numpy", numpy),
                                                 ("numpy_nudged", nudged))}}
    return out


def env_rates(quick: bool) -> list[dict]:
    """Steps/s of the (dc, ej) blend env against the ej env, single and vector."""
    rows = []
    for env_id, steps, sizes in ENVS:
        steps = max(steps // 20, 20) if quick else steps
        for label, kwargs in (("ej", {"inverse": "ej"}),
                              ("blend dc/ej", {"inverse": "blend", "blend": BLEND}),
                              ("blend dc/ej numpy", {"inverse": "blend", "blend": BLEND,
                                                     "kernel": "numpy"})):
            env: Any = gym.make(env_id, **kwargs).unwrapped
            numpy = kwargs.get("kernel") == "numpy"
            rate, cpu = _rates(env, max(steps // 20, 10) if numpy else steps)
            rows.append({"env": env_id, "inverse": label, "num_envs": 1, "steps_per_s": rate,
                         "cpu_steps_per_s": cpu, "engine": env.core.engine})
            env.close()
            if numpy:
                continue
            for n in sizes[:1] if quick else sizes:
                make = native(env_id, **kwargs)
                rate, cpu, engine = vector_rates(make, n, 0.1 if quick else 0.5)
                rows.append({"env": env_id, "inverse": label, "num_envs": n,
                             "steps_per_s": rate, "cpu_steps_per_s": cpu, "engine": engine})
    return rows


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="write the figures as JSON with their manifest")
    parser.add_argument("--paths", type=int, default=16, help="test paths per robot (<= 64)")
    parser.add_argument("--quick", action="store_true", help="a smoke run: 2 paths, few steps")
    args = parser.parse_args(argv)
    count = 2 if args.quick else args.paths
    if not 1 <= count <= 64:
        raise SystemExit(f"--paths must be in [1, 64], got {args.paths}")
    if args.out:  # a folder that cannot be made fails now, not after the run
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    compile_first()  # on an empty cache the env rows would time numpy
    start = time.perf_counter()
    result: dict = {"heldout": {}, "envs": []}
    for robot in ROBOTS:
        result["heldout"][robot] = heldout_rows(robot, count, CYCLES)
        print(robot, json.dumps(result["heldout"][robot]), flush=True)
    result["envs"] = env_rates(args.quick)
    for row in result["envs"]:
        print(f"{row['env']} {row['inverse']} x{row['num_envs']}: {row['steps_per_s']:.0f} "
              f"steps/s ({row['cpu_steps_per_s']:.0f} per CPU s, {row['engine']})", flush=True)
    if args.out:
        command = command_line("ikgym.benchmarks.perf.blend_speed", argv)
        result["manifest"] = provenance(command.strip(), time.perf_counter() - start)
        write_atomic(args.out, json.dumps(result, indent=1) + "\n")
        print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()
