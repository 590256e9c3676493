"""Argument checks shared by the models: every bad input becomes a ``ValueError`` naming it."""

from __future__ import annotations

import os
import stat

import numpy as np


def finite_array(value, name: str, last_dim: int | None = None) -> np.ndarray:
    """``value`` as a float array, checked finite and (optionally) with last axis ``last_dim``.

    >>> finite_array([1, 2], "q", 2)
    array([1., 2.])
    >>> finite_array([1.0, float("nan")], "q")
    Traceback (most recent call last):
    ...
    ValueError: q must be finite, got [1.0, nan]
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be numeric, got {value!r}") from err
    if last_dim is not None and (arr.ndim == 0 or arr.shape[-1] != last_dim):
        raise ValueError(
            f"{name} must have shape (..., {last_dim}), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


def positive_vector(value, name: str, length: int | None = None) -> np.ndarray:
    """A 1-D vector of strictly positive finite numbers (link lengths, masses).

    >>> positive_vector([1.0, -0.5], "lengths")
    Traceback (most recent call last):
    ...
    ValueError: lengths must be positive, got [1.0, -0.5]
    """
    arr = finite_array(value, name)
    if arr.ndim != 1 or (length is not None and arr.size != length):
        want = f"{length} values" if length is not None else "a 1-D sequence"
        raise ValueError(f"{name} must be {want}, got {value!r}")
    if np.any(arr <= 0):
        raise ValueError(f"{name} must be positive, got {value!r}")
    return arr


def positive_int(value, name: str, minimum: int = 1, maximum: int | None = None) -> int:
    """An integer in [minimum, maximum] (bools and non-integral floats refused), as ``int``.

    >>> positive_int(3.0, "cycles")
    3
    >>> positive_int(0, "cycles")
    Traceback (most recent call last):
    ...
    ValueError: cycles must be an integer >= 1, got 0
    """
    integral = isinstance(value, (int, np.integer)) or (
        isinstance(value, (float, np.floating)) and float(value).is_integer())
    if isinstance(value, bool) or not integral or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be at most {maximum}, got {value!r}")
    return int(value)


def printable(text, limit: int = 200) -> str:
    """User-supplied text made safe to print: quoted, control characters (newlines, terminal
    escapes) and non-printable code points escaped as in ``repr``, cut to ``limit`` characters.

    >>> print(printable("run\\n\\x1b[2J"))
    'run\\n\\x1b[2J'
    """
    s = repr(str(text))
    return s if len(s) <= limit else s[: limit - 4] + "...'"


def read_bounded(path, limit: int, what: str) -> bytes:
    """The bytes of the regular file ``path`` (at most ``limit``), read once (a FIFO or device
    is refused without blocking on it)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as err:
        raise ValueError(f"unreadable {what} ({err.strerror})") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):  # before fdopen, which refuses a directory
        os.close(fd)
        raise ValueError(f"{what} is not a regular file")
    with os.fdopen(fd, "rb") as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"{what} is larger than {limit >> 20} MiB" if limit >= 1 << 20
                         else f"{what} is larger than {limit} bytes")
    return data
