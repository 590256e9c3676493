"""The cold start: what a user waits for with an empty numba cache, and a warm start beside
Gymnasium's CartPole-v1.

Run: ``python -m ikgym.benchmarks.perf.cold_start [--out docs/results/cold-start.json]``. Each
figure is the wall time of a fresh process (interpreter start included) with its own empty
``NUMBA_CACHE_DIR``:

* ``first_step_auto_s``: the README's env snippet (``gym.make``, its default ``kernel="auto"``)
  to its first step, and ``compiled_after_s``: to the first reset whose episode runs compiled
  (the env resets and steps on numpy meanwhile, as a training loop would);
* ``first_step_numba_s``: the same snippet with ``kernel="numba"``, which waits for the compiler;
* ``bench_quick_s``: ``ikgym bench --quick``, and ``bench_compile_s``: its compile of the
  entry kernels it needs, side by side before its workers start (its meta's
  ``compile_seconds``);
* ``compile_s``: each entry kernel compiled alone (``python -m ikgym.envs.warmup NAME``);
* ``warm_make_reset_step_s`` beside ``cartpole_make_reset_step_s``: a process that imports,
  makes, resets and steps once, on a filled cache, medians of ``--repeats`` runs (its first
  episode runs on numpy), and ``warm_compiled_after_s``: the snippet on a filled cache to its
  first compiled step (the second episode's, which imports numba and loads the kernel);

with the machine's load average before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

from ..provenance import write_result

SNIPPET = """
import json, time
start = time.perf_counter()
import gymnasium as gym, numpy as np
import ikgym.envs
env = gym.make("ikgym/Planar3R-v0", inverse="ej", task="cycle", kernel={kernel!r})
obs, info = env.reset(seed=0)
env.step(env.action_space.sample())
first = time.perf_counter() - start
engine, compiled, resets = info["engine"], None, 0
while engine != "numba" and time.perf_counter() - start < {wait}:
    for _ in range(100):
        *_, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            break
    obs, info = env.reset()
    engine, resets = info["engine"], resets + 1
if engine == "numba":
    env.step(env.action_space.sample())
    compiled = time.perf_counter() - start
print(json.dumps({{"first_step_s": first, "compiled_after_s": compiled, "resets": resets}}))
"""
CARTPOLE = ("import gymnasium as gym; env = gym.make('CartPole-v1'); env.reset(seed=0); "
            "env.step(env.action_space.sample())")
#: the entry kernels (ikgym.envs.compiled), named here so that this script loads no numba
ENTRIES = ("kinematic_step", "dynamic_step", "kinematic_step_tree", "dynamic_step_tree")
WARM = ("import gymnasium as gym, ikgym.envs; env = gym.make('ikgym/Planar3R-v0', "
        "inverse='ej', task='cycle'); env.reset(seed=0); env.step(env.action_space.sample())")


def _run(argv, cache: str, cwd: str) -> tuple[float, str]:
    start = time.perf_counter()
    out = subprocess.run(argv, env=dict(os.environ, NUMBA_CACHE_DIR=cache), cwd=cwd,
                         capture_output=True, text=True, check=True)
    return time.perf_counter() - start, out.stdout


def cold_start(repeats: int, wait: float) -> dict:
    work = tempfile.mkdtemp(prefix="ikgym-cold-")
    try:
        def fresh(name):
            path = os.path.join(work, name)
            os.mkdir(path)
            return path

        load = os.getloadavg()[0]
        _, out = _run([sys.executable, "-c", SNIPPET.format(kernel="auto", wait=wait)],
                      fresh("auto"), work)
        auto = json.loads(out.strip().splitlines()[-1])
        _, out = _run([sys.executable, "-c", SNIPPET.format(kernel="numba", wait=0)],
                      fresh("numba"), work)
        numba = json.loads(out.strip().splitlines()[-1])
        ikgym = shutil.which("ikgym") or sys.exit("ikgym is not on PATH: pip install -e .")
        bench, _ = _run([ikgym, "bench", "--quick", "--out", fresh("bench-out")],
                        fresh("bench"), work)
        with open(os.path.join(work, "bench-out", "leaderboard.json")) as f:
            bench_compile = json.load(f)["meta"]["compile_seconds"]
        alone = {name: round(_run([sys.executable, "-m", "ikgym.envs.warmup", name],
                                  fresh(f"alone-{name}"), work)[0], 1)
                 for name in ENTRIES}
        warm_cache = os.path.join(work, "numba")  # filled by the kernel="numba" run
        warm, cart = [], []
        for _ in range(repeats):
            warm.append(_run([sys.executable, "-c", WARM], warm_cache, work)[0])
            cart.append(_run([sys.executable, "-c", CARTPOLE], warm_cache, work)[0])
        _, out = _run([sys.executable, "-c", SNIPPET.format(kernel="auto", wait=wait)],
                      warm_cache, work)
        warm_auto = json.loads(out.strip().splitlines()[-1])
        return {"first_step_auto_s": round(auto["first_step_s"], 2),
                "compiled_after_s": (None if auto["compiled_after_s"] is None
                                     else round(auto["compiled_after_s"], 1)),
                "resets_before_compiled": auto["resets"],
                "first_step_numba_s": round(numba["first_step_s"], 1),
                "bench_quick_s": round(bench, 1),
                "bench_compile_s": bench_compile,
                "compile_s": alone,
                "warm_make_reset_step_s": round(statistics.median(warm), 2),
                "cartpole_make_reset_step_s": round(statistics.median(cart), 2),
                "warm_compiled_after_s": (None if warm_auto["compiled_after_s"] is None
                                          else round(warm_auto["compiled_after_s"], 2)),
                "load_average": [round(load, 2), round(os.getloadavg()[0], 2)]}
    finally:
        shutil.rmtree(work, ignore_errors=True)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m ikgym.benchmarks.perf.cold_start",
                                description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=9, choices=range(1, 101), metavar="N",
                   help="warm processes of each kind (default 9, at most 100)")
    p.add_argument("--wait", type=int, default=600, choices=range(1, 3601), metavar="S",
                   help="longest wait for the compiled engine, seconds (default 600, at most "
                   "3600)")
    p.add_argument("--out", default="docs/results/cold-start.json", help="result file")
    args = p.parse_args(argv)
    start = time.perf_counter()
    results = cold_start(args.repeats, args.wait)
    print(json.dumps(results, indent=1))
    write_result(args.out, "cold_start", argv, time.perf_counter() - start, results)


if __name__ == "__main__":
    main()
