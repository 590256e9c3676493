"""Command-line number types shared by ``ikgym`` and the RL scripts: plain decimals only."""

from __future__ import annotations

import argparse
import math
import re
import unicodedata

_INT = re.compile(r"[+-]?[0-9]+")  # [0-9], not \d: that takes any Unicode digit ("٣", "６")
#: the most digits of an integer typed on the command line (every size ikgym takes is < 2^64;
#: Python's int() refuses more than 4300 with a hint about sys.set_int_max_str_digits)
MAX_DIGITS = 20
_FLOAT = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?")


def integer(text: str) -> int:
    """A plain decimal integer (no ``1_0``, no ``0x10``, no ``1e3``): argparse ``type``."""
    if not _INT.fullmatch(text.strip()):
        raise argparse.ArgumentTypeError(f"{text[:40]!r} is not a plain decimal integer")
    if len(text.strip().lstrip("+-")) > MAX_DIGITS:
        raise argparse.ArgumentTypeError(f"{text.strip()[:20]}... has more than {MAX_DIGITS} "
                                         f"digits; give a smaller number")
    return int(text)


def number(text: str) -> float:
    """A plain finite decimal number (no ``1_0``, ``nan``, ``inf``): argparse ``type``."""
    if not _FLOAT.fullmatch(text.strip()) or not math.isfinite(float(text)):
        raise argparse.ArgumentTypeError(f"{text!r} is not a plain finite decimal number")
    return float(text)


def bounded(lo: int, hi: int):
    """An argparse ``type``: a plain decimal integer in [lo, hi] (ASCII digits only: ``٢`` and
    ``0_2`` are refused, as are sizes no run could hold).

    >>> bounded(1, 8)("3")
    3
    >>> bounded(1, 8)("0")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: 0 is not in [1, 8]
    """
    def parse(text: str) -> int:
        value = integer(text)
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{value} is not in [{lo}, {hi}]")
        return value

    parse.__name__ = f"integer in [{lo}, {hi}]"
    return parse


def folder(text: str) -> str:
    """An argparse ``type`` for ``--out``: a non-empty folder name without control characters
    (C0, DEL and C1: U+0080-U+009F, which some terminals take as escapes, e.g. U+009B CSI)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty folder name; give an output folder")
    if any(unicodedata.category(c) == "Cc" for c in text):
        raise argparse.ArgumentTypeError(f"{text!r} holds control characters")
    return text


#: one bound per size a user can type, shared by every subcommand
SEED = bounded(0, 2**32 - 1)
WORKERS = bounded(1, 4096)  # the machine's cores are checked by pool.check_workers
N_TRIALS = bounded(1, 10_000)
N_ENVS = bounded(1, 1024)
DECISIONS = bounded(1, 10**8)
MAX_SEEDS = 1024


def seed_list(text: str) -> list[int]:
    """``0,1,2`` or ``0-4`` -> distinct seeds in [0, 2^32 - 1], at most :data:`MAX_SEEDS`.

    >>> seed_list("0-2"), seed_list("5,3")
    ([0, 1, 2], [5, 3])
    """
    parts = text.split("-") if "-" in text else text.split(",")
    if not all(_INT.fullmatch(p.strip()) for p in parts) or ("-" in text and len(parts) != 2):
        raise ValueError(f"--seeds must be like 0,1,2 or 0-4 (ASCII digits), got {text[:80]!r}")
    if any(len(p.strip().lstrip("+")) > MAX_DIGITS for p in parts):
        raise ValueError(f"--seeds must be in [0, 2^32 - 1], got {text[:80]!r}")
    values = [int(p) for p in parts]
    if min(values) < 0 or max(values) > 2**32 - 1:
        raise ValueError(f"--seeds must be in [0, 2^32 - 1], got {text!r}")
    if "-" in text:
        lo, hi = values
        if hi < lo or hi - lo + 1 > MAX_SEEDS:
            raise ValueError(f"--seeds {text!r} must be an increasing range of at most "
                             f"{MAX_SEEDS} seeds")
        return list(range(lo, hi + 1))
    if len(values) > MAX_SEEDS or len(set(values)) != len(values):
        raise ValueError(f"--seeds must be at most {MAX_SEEDS} distinct seeds, got {text!r}")
    return values


def executor_options(p) -> None:
    """--executor, --address, --workers and --force-workers, alike for every command that runs
    work in parallel."""
    p.add_argument("--executor", default="local", choices=("local", "ray"),
                   help="local process pool (default) or ray (the scale extra)")
    p.add_argument("--address", help="Ray cluster to join: auto, host:port or ray://host:port "
                   "(default with --executor ray: a local Ray instance of --workers CPUs)")
    p.add_argument("--workers", type=WORKERS,
                   help="parallel workers (default: up to 2; at most the machine's cores)")
    p.add_argument("--force-workers", action="store_true",
                   help="allow more --workers than the machine has cores")
