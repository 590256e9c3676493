"""Command-line number types shared by ``ikgym`` and the RL scripts: plain decimals only."""

from __future__ import annotations

import argparse
import math
import re

_INT = re.compile(r"[+-]?[0-9]+")
_FLOAT = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?")


def integer(text: str) -> int:
    """A plain decimal integer (no ``1_0``, no ``0x10``, no ``1e3``): argparse ``type``."""
    if not _INT.fullmatch(text.strip()):
        raise argparse.ArgumentTypeError(f"{text!r} is not a plain decimal integer")
    return int(text)


def number(text: str) -> float:
    """A plain finite decimal number (no ``1_0``, ``nan``, ``inf``): argparse ``type``."""
    if not _FLOAT.fullmatch(text.strip()) or not math.isfinite(float(text)):
        raise argparse.ArgumentTypeError(f"{text!r} is not a plain finite decimal number")
    return float(text)
