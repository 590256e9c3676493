"""What numba's optimisation level buys: the compile of an entry kernel against the steps/s
of the vector env it runs.

Run: ``python -m ikgym.benchmarks.perf.opt_levels [--out docs/results/opt-levels.json]`` (about
four minutes). For each ``NUMBA_OPT`` level a fresh process with its own empty
``NUMBA_CACHE_DIR`` compiles ``kinematic_step`` (``compile_s``: the kernel's first call, numba's
import excluded) and then steps ``ikgym/Planar3R-v0`` (``inverse="ej"``) at 4096 envs
(``steps_per_s``, as the speed table measures it).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

from tqdm import tqdm

from ..provenance import write_result

LEVELS = (0, 1, 2, 3)  #: numba's levels; 3 is its default
PROBE = """
import json
from ikgym.envs.warmup import compile_kernels
from ikgym.benchmarks.perf.env_speed import native, vector_rate
(done,) = compile_kernels(["kinematic_step"])
rate = vector_rate(native("ikgym/Planar3R-v0", inverse="ej"), 4096)
print(json.dumps({"compile_s": round(done.seconds, 1), "steps_per_s": round(rate),
                  "from_cache": done.from_cache}))
"""


def opt_level(level: int) -> dict:
    """One level's compile and step rate, in a fresh process with an empty cache."""
    with tempfile.TemporaryDirectory(prefix="ikgym-opt-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, NUMBA_OPT=str(level))
        out = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=cache,
                             capture_output=True, text=True, check=True).stdout
    row = json.loads(out.strip().splitlines()[-1])
    if row.pop("from_cache"):
        raise RuntimeError(f"NUMBA_OPT={level}: kinematic_step loaded from an empty cache")
    return {"NUMBA_OPT": level, **row}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m ikgym.benchmarks.perf.opt_levels",
                                description=__doc__.splitlines()[0])
    p.add_argument("--out", default="docs/results/opt-levels.json", help="result file")
    args = p.parse_args(argv)
    start = time.perf_counter()
    load = os.getloadavg()[0]
    rows = [opt_level(level) for level in tqdm(LEVELS, desc="NUMBA_OPT", unit="level")]
    results = {"levels": rows, "load_average": [round(load, 2), round(os.getloadavg()[0], 2)]}
    print(json.dumps(results, indent=1))
    write_result(args.out, "opt_levels", argv, time.perf_counter() - start, results)


if __name__ == "__main__":
    main()
