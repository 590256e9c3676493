"""How long the cheap commands take to start: ``ikgym --version`` and every ``COMMAND --help``,
beside ``python -c "import gymnasium"`` and a bare ``python -c pass`` measured in the same run.

Run: ``python -m ikgym.benchmarks.perf.start_time [--repeats 15] [--out FILE]``. Each command
runs ``--repeats`` times in a fresh process, interleaved with the references so that a change
in the machine's load reaches all alike; the figures are medians of the wall time.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

from ..provenance import write_result

COMMANDS = ("fit", "bench", "train", "train-paths", "heldout", "tune", "compile", "report")
REFERENCES = {"python -c pass": [sys.executable, "-c", "pass"],
              'python -c "import gymnasium"': [sys.executable, "-c", "import gymnasium"]}


def timed(argv: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   cwd=tempfile.gettempdir())
    return time.perf_counter() - start


def start_times(repeats: int) -> dict[str, float]:
    """Median wall seconds of each command's start, in one interleaved run."""
    ikgym = shutil.which("ikgym") or sys.exit("ikgym is not on PATH: pip install -e .")
    cases = {**REFERENCES, "ikgym --version": [ikgym, "--version"],
             **{f"ikgym {c} --help": [ikgym, c, "--help"] for c in COMMANDS}}
    for argv in cases.values():  # once, untimed: the files in the page cache
        timed(argv)
    times: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(repeats):
        for name, argv in cases.items():
            times[name].append(timed(argv))
    return {name: round(statistics.median(t), 3) for name, t in times.items()}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m ikgym.benchmarks.perf.start_time",
                                description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=15, choices=range(1, 201), metavar="N",
                   help="fresh processes per command (default 15, at most 200)")
    p.add_argument("--out", default="docs/results/start-time.json", help="result file")
    args = p.parse_args(argv)
    start = time.perf_counter()
    medians = start_times(args.repeats)
    for name, seconds in medians.items():
        print(f"{seconds:6.3f} s  {name}")
    write_result(args.out, "start_time", argv, time.perf_counter() - start,
                 {"repeats": args.repeats, "median_s": medians})


if __name__ == "__main__":
    main()
