"""Wall time of every ``ikgym fit`` command the README shows, one subprocess each.

Run: ``python -m ikgym.benchmarks.perf.fit_speed [--out docs/results/fit_speed.json]``. Per
command: the process's wall and CPU time (import included; CPU time is what a loaded machine
inflates least), the fit's own wall time (``seconds`` of ``--json``), the rule, points, the
quadrature error and whether it converged; with ``OPENBLAS_NUM_THREADS=1`` as well as without
(on a loaded machine BLAS threads only wait).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

from ..provenance import write_result

#: the README's fit commands (the 4R's --save dropped: no file is written)
COMMANDS = (
    ["fit"],
    ["fit", "--robot", "puma560"],
    ["fit", "--robot", "planar", "--lengths", "1,1,1,1", "--basis", "polynomial",
     "--degree", "2"],
    ["fit", "--robot", "panda", "--points", "8192"],
)


def run(args, single_thread: bool) -> dict:
    env = dict(os.environ)
    if single_thread:
        env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "ikgym.benchmarks.cli", *args, "--json", "--quiet"]
    t0, used = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=1800)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime + after.ru_stime - used.ru_utime - used.ru_stime
    if done.returncode != 0:
        return {"wall [s]": wall, "error": done.stderr.strip()[-300:]}
    report = json.loads(done.stdout)
    return {"wall [s]": wall, "process cpu [s]": cpu, "fit [s]": report["seconds"],
            "rule": report["rule"], "points": report["points"],
            "quadrature_error": report["quadrature_error"], "converged": report["converged"]}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m ikgym.benchmarks.perf.fit_speed")
    p.add_argument("--out", help="write the figures as JSON (e.g. docs/results/fit_speed.json)")
    args = p.parse_args(argv)
    t0, results = time.perf_counter(), {}
    for cmd in COMMANDS:
        name = "ikgym " + " ".join(cmd)
        results[name] = {"threads": run(cmd, False), "one BLAS thread": run(cmd, True)}
        for label, r in results[name].items():
            print(f"{name} [{label}]: " + ", ".join(f"{k} {v}" for k, v in r.items()))
    if args.out:
        write_result(args.out, "fit_speed", argv, time.perf_counter() - t0, results)


if __name__ == "__main__":
    main()
