"""Argument checks shared by every package: every bad argument is a ``ValueError`` that names it
and says what to give, quoting the value escaped and cut short (:func:`shown`), whatever its size.
``ValueError`` also for a wrong type: ``gym.make`` re-raises a ``TypeError`` with every keyword
argument appended, unbounded."""

from __future__ import annotations

import math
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
        raise ValueError(f"{name} must be numeric, got {shown(value)}") from err
    if last_dim is not None and (arr.ndim == 0 or arr.shape[-1] != last_dim):
        raise ValueError(
            f"{name} must have shape (..., {last_dim}), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {shown(value)}")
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
        raise ValueError(f"{name} must be {want}, got {shown(value)}")
    if np.any(arr <= 0):
        raise ValueError(f"{name} must be positive, got {shown(value)}")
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
    if isinstance(value, bool) or not integral:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {shown(value)} "
                         f"({type(value).__name__})")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {shown(value)}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be at most {maximum}, got {shown(value)}")
    return int(value)


def printable(text, limit: int = 200) -> str:
    """User-supplied text made safe to print: quoted, control characters (newlines, terminal
    escapes) and non-printable code points escaped as in ``repr``, cut to ``limit`` characters.

    >>> print(printable("run\\n\\x1b[2J"))
    'run\\n\\x1b[2J'
    """
    s = repr(str(text))
    return s if len(s) <= limit else s[: limit - 4] + "...'"


#: characters of a user's value an error message quotes at most
SHOWN = 200


def shown(value) -> str:
    """``value`` as an error message quotes it: text as :func:`printable` gives it (quoted,
    control characters escaped, cut to :data:`SHOWN`), anything else as its repr, escaped and
    cut the same way.

    >>> shown("a" * 1000)[-8:], shown([1.0, float("nan")]), shown(True)
    ("aaaa...'", '[1.0, nan]', 'True')
    """
    if isinstance(value, str):
        return printable(value, SHOWN)
    try:
        text = repr(value)
    except Exception:  # an int past Python's digit limit, a repr that raises
        kind = type(value).__name__
        return f"{'an' if kind[:1] in 'aeiou' else 'a'} {kind} too long to print"
    if len(text) <= SHOWN and text.isprintable():
        return text
    return printable(text, SHOWN)[1:-1]  # printable's escapes and cut, without its quotes


def finite_number(value, name: str, want: str = "a finite number") -> float:
    """``value`` as a float if it is a real, finite number (bools, text and arrays are not)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be {want}, got {shown(value)} ({type(value).__name__})")
    try:
        x = float(value)
    except OverflowError:  # an int beyond the floats
        x = math.inf
    if not math.isfinite(x):
        raise ValueError(f"{name} must be {want}, got {shown(value)}")
    return x


def positive(value, name: str, maximum: float | None = None) -> float:
    """A finite number > 0 (at most ``maximum``), as ``float``.

    >>> positive(True, "dt")
    Traceback (most recent call last):
    ...
    ValueError: dt must be a positive number, got True (bool)
    """
    x = finite_number(value, name, "a positive number")
    if x <= 0:
        raise ValueError(f"{name} must be a positive number, got {shown(value)}")
    if maximum is not None and x > maximum:
        raise ValueError(f"{name} must be at most {maximum:g}, got {shown(value)}")
    return x


def non_negative(value, name: str, maximum: float | None = None) -> float:
    """A finite number >= 0 (in [0, ``maximum``]), as ``float``.

    >>> non_negative(-5, "gain", maximum=1.0)
    Traceback (most recent call last):
    ...
    ValueError: gain must be a number in [0, 1], got -5
    """
    want = "a finite number >= 0" if maximum is None else f"a number in [0, {maximum:g}]"
    x = finite_number(value, name, want)
    if x < 0 or (maximum is not None and x > maximum):
        raise ValueError(f"{name} must be {want}, got {shown(value)}")
    return x


def finite_rows(value, name: str, size: int | None, what: str, batched: bool = True
                ) -> np.ndarray:
    """``value`` as a float array of shape (..., size) (``batched=False``: (size,); ``size``
    None: any) of finite real numbers; ``what`` says what the entries are (in the message).

    >>> finite_rows([0.1, float("inf")], "y_d", 2, "2 task coordinates")
    Traceback (most recent call last):
    ...
    ValueError: y_d must be finite, got array([0.1, inf])
    """
    try:
        raw = np.asarray(value)
    except ValueError:  # ragged nesting
        raw = np.asarray(None)
    if raw.dtype.kind not in "fiu":
        raise ValueError(f"{name} must be numbers ({what}), got {shown(value)}")
    arr = raw.astype(float)
    if (size is not None and arr.shape[-1:] != (size,)) or (not batched and arr.ndim != 1):
        want = f"end in {what}" if batched else f"be {what}"
        raise ValueError(f"{name} must {want}, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {shown(arr)}")
    return arr


def choice(value, name: str, choices) -> str:
    """``value`` if it is one of ``choices`` (names), else a ValueError listing them."""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"unknown {name} {shown(value)}; choose one of {', '.join(choices)}")
    return value


def json_number(x, lo: float = -math.inf, hi: float = math.inf) -> bool:
    """Whether ``x`` is a JSON number (not a bool, not a string such as "0.1") that is finite
    and in [lo, hi]; an integer too large for a float (10**400) is out of range, not an
    OverflowError."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    try:
        x = float(x)
    except OverflowError:
        return False
    return math.isfinite(x) and lo <= x <= hi


def json_numbers(value, shape: tuple[int, ...]) -> bool:
    """Whether ``value`` is nested lists of :func:`json_number` of exactly ``shape``."""
    if not shape:
        return json_number(value)
    return (isinstance(value, list) and len(value) == shape[0]
            and all(json_numbers(v, shape[1:]) for v in value))


def read_bounded(path, limit: int, what: str, follow_symlinks: bool = True) -> bytes:
    """The bytes of the regular file ``path`` (at most ``limit``), read once (a FIFO or device
    is refused without blocking on it; ``follow_symlinks=False``: a symbolic link too, in the
    same open)."""
    flags = os.O_RDONLY | os.O_NONBLOCK | (0 if follow_symlinks else getattr(os, "O_NOFOLLOW", 0))
    try:
        fd = os.open(path, flags)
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
