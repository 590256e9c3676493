"""The cold start: compiling the env kernels into an empty numba cache, then loading them.

Run: ``python -m ikgym.benchmarks.perf.cold_start [--source DIR]``. A child process with a fresh
``NUMBA_CACHE_DIR`` makes Planar3R-v0 and Planar3R-Dynamics-v0 and takes one step of each
(which compiles every kernel the envs run); a second child does the same on the filled cache.
Each reports wall and CPU seconds (CPU time is the figure that survives a loaded machine) and the
number of compiled specialisations of ikgym's own functions. ``--source`` runs another checkout
(a folder holding ``ikgym/robots``, ``ikgym/envs``, ... as ``git archive`` gives them).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

CHILD = """
import gc, json, time
import numpy as np
import gymnasium as gym
import ikgym.envs
from numba.core.registry import CPUDispatcher
start = time.perf_counter()
for env_id in ("ikgym/Planar3R-v0", "ikgym/Planar3R-Dynamics-v0"):
    env = gym.make(env_id)
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape, np.float32))
kernels = [d for d in gc.get_objects() if isinstance(d, CPUDispatcher)
           and d.py_func.__module__.startswith("ikgym")]
print(json.dumps({"first_steps_s": time.perf_counter() - start,
                  "specialisations": sum(len(d.signatures) for d in kernels),
                  "functions": sum(bool(d.signatures) for d in kernels)}))
"""


def run(cache: str, source: str | None) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    if source:
        env["PYTHONPATH"] = source
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True,
                         text=True, check=True, cwd=tempfile.gettempdir())
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    result["wall_s"] = time.perf_counter() - start
    result["cpu_s"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return result


def cold_start(source: str | None = None) -> dict:
    """{"cold": ..., "warm": ...}: the two runs' figures and the machine's load."""
    with tempfile.TemporaryDirectory(prefix="ikgym-cold-") as cache:
        cold = run(cache, source)
        warm = run(cache, source)
    return {"cold": cold, "warm": warm, "load_average": os.getloadavg()[0]}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--source", help="run this checkout instead of the installed ikgym")
    args = p.parse_args(argv)
    print(json.dumps(cold_start(args.source), indent=1))


if __name__ == "__main__":
    main()
