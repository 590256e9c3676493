"""Regions of joint space over which the approximation error (13) is integrated."""

from __future__ import annotations

import ast
import operator
import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

_OPS: dict[type, Callable[..., float]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
    ast.Div: operator.truediv, ast.USub: operator.neg, ast.UAdd: operator.pos}


#: what a bound may be written with: plain decimal numbers, pi, + - * / and parentheses
_BOUND = re.compile(r"[0-9.eE+\-*/() \t]*(pi[0-9.eE+\-*/() \t]*)*")
MAX_BOUND_CHARS = 200
#: a joint range is resolved when differences across it keep half the float64 digits: it must be
#: wider than sqrt(eps) ~ 1.5e-8 times max(1, |lo|, |hi|) (absolute below 1, relative above)
MIN_WIDTH = float(np.sqrt(np.finfo(float).eps))
#: the largest |bound|: beyond 1 / sqrt(eps) ~ 6.7e7 the rounding of q alone exceeds that
#: resolution (q is radians or metres; sin and cos of such angles carry no digits of the range)
MAX_BOUND = 1 / MIN_WIDTH


def _number(text: str) -> float:
    """A number or an arithmetic expression in ``pi`` (``-pi/2``, ``3*pi/4``); nothing else
    (no ``1_0``, ``0x10`` or names): ValueError, as for a division by zero."""
    if len(text) > MAX_BOUND_CHARS or not _BOUND.fullmatch(text):
        raise ValueError(f"not a number: {text[:40]!r}")

    def value(node):
        if (isinstance(node, ast.Constant) and isinstance(node.value, (int, float))
                and not isinstance(node.value, bool)):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id == "pi":
            return float(np.pi)
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](value(node.left), value(node.right))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](value(node.operand))
        raise ValueError(f"not a number: {text!r}")

    try:
        return value(ast.parse(text.strip(), mode="eval").body)
    except ZeroDivisionError:
        raise ValueError(f"{text.strip()!r} divides by zero") from None
    except (OverflowError, RecursionError, MemoryError):
        raise ValueError(f"{text.strip()[:40]!r} is out of range") from None


@dataclass(frozen=True)
class Box:
    """The box Q = {q : lo_i < q_i < hi_i} (the paper's regions are (0, pi/2)^n)."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]

    def __post_init__(self):
        lo, hi = np.asarray(self.lo, dtype=float), np.asarray(self.hi, dtype=float)
        if lo.ndim != 1 or lo.shape != hi.shape or lo.size == 0:
            raise ValueError(
                f"region bounds must be two non-empty sequences of equal length, got lo={self.lo!r}"
                f", hi={self.hi!r}"
            )
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ValueError(f"region bounds must be finite, got lo={self.lo!r}, hi={self.hi!r}")
        bad = np.flatnonzero(hi <= lo)
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"region is empty or inverted on joint {i + 1}: lo={lo[i]} >= hi={hi[i]}; "
                f"give lo < hi for every joint"
            )
        big = np.flatnonzero(np.maximum(np.abs(lo), np.abs(hi)) > MAX_BOUND)
        if big.size:
            i = int(big[0])
            raise ValueError(
                f"region bound on joint {i + 1} is too large: ({lo[i]:.4g}, {hi[i]:.4g}) leaves "
                f"+-{MAX_BOUND:.2g} (1/sqrt(eps), beyond which float64 cannot resolve q to "
                f"{MIN_WIDTH:.1e}); give bounds within +-{MAX_BOUND:.2g}")
        scale = MIN_WIDTH * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))
        thin = np.flatnonzero(hi - lo < scale)
        if thin.size:
            i = int(thin[0])
            raise ValueError(
                f"region is degenerate on joint {i + 1}: ({float(lo[i])!r}, {float(hi[i])!r}) is "
                f"{hi[i] - lo[i]:.3g} wide, narrower than sqrt(eps) x max(1, |lo|, |hi|) = "
                f"{scale[i]:.3g} (the quadrature cannot resolve it); widen joint {i + 1}'s range")
        if np.sum(np.log(hi - lo)) > np.log(np.finfo(float).max):
            raise ValueError(f"region volume overflows float64 ({lo.size} joints, widths up to "
                             f"{np.max(hi - lo):.3g}); give narrower ranges")
        object.__setattr__(self, "lo", tuple(lo.tolist()))
        object.__setattr__(self, "hi", tuple(hi.tolist()))

    @classmethod
    def cube(cls, n: int, lo: float = 0.0, hi: float = np.pi / 2) -> Box:
        return cls((lo,) * n, (hi,) * n)

    @classmethod
    def parse(cls, text: str) -> Box:
        """From ``"lo:hi,lo:hi,..."`` (numbers or expressions in ``pi``, e.g. ``0:pi/2``)."""
        pairs = []
        for i, part in enumerate(text.split(",")):
            try:
                lo, hi = (_number(x) for x in part.split(":"))
            except (ValueError, SyntaxError) as err:
                why = f" ({err})" if not isinstance(err, SyntaxError) and "unpack" not in \
                    str(err) else ""
                raise ValueError(
                    f"cannot read region {text[:80]!r} at joint {i + 1}{why}: write lo:hi per "
                    f"joint, comma-separated, e.g. 0:pi/2,0:pi/2,0:pi/2"
                ) from None
            pairs.append((lo, hi))
        return cls(tuple(p[0] for p in pairs), tuple(p[1] for p in pairs))

    @property
    def n(self) -> int:
        return len(self.lo)

    @property
    def volume(self) -> float:
        return float(np.prod(np.subtract(self.hi, self.lo)))

    def to_dict(self) -> dict:
        return {"lo": list(self.lo), "hi": list(self.hi)}
