"""Basis functions phi(q) of the Ritz method (eq. (20)), with their Jacobians D phi(q), batched.

A basis is any object with ``n`` (joints), ``p`` (functions), ``values(q) -> (..., p)`` and
``jacobian(q) -> (..., p, n)``; the built-in ones also give ``spec()``, a JSON-able dict that
:func:`from_spec` turns back into the basis.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np

from ..robots import positive_int
from ..robots.validation import shown


class Basis(Protocol):
    @property
    def n(self) -> int: ...

    @property
    def p(self) -> int: ...

    def values(self, q: np.ndarray) -> np.ndarray: ...

    def jacobian(self, q: np.ndarray) -> np.ndarray: ...


def _integers(obj, *names: str) -> None:
    """Check the named fields of a frozen basis as integers >= 1 and store them as ``int``."""
    for name in names:
        object.__setattr__(obj, name, positive_int(getattr(obj, name), name))


#: most basis functions p a built-in basis may have: the Ritz matrix Q is p x p and every
#: quadrature node evaluates D phi, p x n (10^4 functions: Q alone is 800 MB)
MAX_FUNCTIONS = 10_000


def _bounded(p: int, what: str) -> None:
    if p > MAX_FUNCTIONS:
        count = p if p < 10**9 else f"{p:.3g}"
        raise ValueError(f"{what} has p = {count} basis functions, more than {MAX_FUNCTIONS} (the "
                         f"Ritz matrix is p x p and each quadrature node evaluates p x n "
                         f"derivatives); lower the degree")


@dataclass(frozen=True)
class Linear:
    """phi(q) = q: the paper's choice, h(q) = c^T q (Section 5.2). D phi = I_n."""

    n: int

    def __post_init__(self):
        _integers(self, "n")

    @property
    def p(self) -> int:
        return self.n

    def values(self, q):
        return np.asarray(q, dtype=float)

    def jacobian(self, q):
        q = np.asarray(q, dtype=float)
        return np.broadcast_to(np.eye(self.n), q.shape[:-1] + (self.n, self.n))

    def spec(self) -> dict:
        return {"name": "linear", "n": self.n}


@dataclass(frozen=True)
class Polynomial:
    """All monomials q^alpha with ``1 <= |alpha| <= degree`` (no constant: it drops out of Dh).

    Degree 1 is :class:`Linear`; higher degrees contain it, so a richer fit is never worse.
    """

    n: int
    degree: int

    def __post_init__(self):
        _integers(self, "n", "degree")
        _bounded(self.p, f"a polynomial basis of degree {self.degree} in {self.n} joints")

    @cached_property
    def exponents(self) -> np.ndarray:
        """(p, n) integer exponents, ordered by total degree, then lexicographically (one
        monomial per multiset of d joints, d = 1..degree: p of them, not (degree + 1)^n)."""
        rows = [tuple(np.bincount(joints, minlength=self.n).tolist())
                for d in range(1, self.degree + 1)
                for joints in itertools.combinations_with_replacement(range(self.n), d)]
        rows.sort(key=lambda a: (sum(a), tuple(-x for x in a)))
        E = np.array(rows, dtype=int).reshape(-1, self.n)
        E.flags.writeable = False  # cached: shared by every call
        return E

    @property
    def p(self) -> int:
        """C(n + degree, degree) - 1: the monomials of degree 1..degree in n variables."""
        return math.comb(self.n + self.degree, self.degree) - 1

    def _factors(self, q):
        """q_j^(a_j) for every monomial a and joint j, (..., p, n), from a table of powers."""
        q = np.asarray(q, dtype=float)
        powers = q[..., :, None] ** np.arange(self.degree + 1)  # (..., n, degree + 1)
        return powers, powers[..., np.arange(self.n), self.exponents]

    def values(self, q):
        return np.prod(self._factors(q)[1], axis=-1)

    def jacobian(self, q):
        E = self.exponents  # d/dq_j q^a = a_j q_j^(a_j - 1) prod_{i != j} q_i^(a_i)
        powers, factors = self._factors(q)
        lowered = powers[..., np.arange(self.n), np.maximum(E - 1, 0)] * E
        # prod_{i != j} from prefix and suffix products (no division, zeros are fine), one
        # joint at a time (n is small; a cumprod along the short last axis is slow)
        others = np.empty(factors.shape)
        acc = np.ones(factors.shape[:-1])
        for j in range(self.n):
            others[..., j] = acc
            acc = acc * factors[..., j]
        acc = np.ones(factors.shape[:-1])
        for j in range(self.n - 1, -1, -1):
            others[..., j] *= acc
            acc = acc * factors[..., j]
        return lowered * others

    def spec(self) -> dict:
        return {"name": "polynomial", "n": self.n, "degree": self.degree}


@dataclass(frozen=True)
class Fourier:
    """q and sin(k q_j), cos(k q_j) for k = 1..order and every joint j (p = n (1 + 2 order)).

    The linear terms are kept (``linear=True``) so that the basis contains the paper's.
    """

    n: int
    order: int
    linear: bool = True

    def __post_init__(self):
        _integers(self, "n", "order")
        _bounded(self.n * (2 * self.order + int(self.linear)),
                 f"a Fourier basis of order {self.order} in {self.n} joints")

    @property
    def p(self) -> int:
        return self.n * (2 * self.order + int(self.linear))

    def values(self, q):
        q = np.asarray(q, dtype=float)
        kq = np.arange(1, self.order + 1)[:, None] * q[..., None, :]  # (..., order, n)
        parts = [np.sin(kq).reshape(q.shape[:-1] + (-1,)),
                 np.cos(kq).reshape(q.shape[:-1] + (-1,))]
        return np.concatenate(([q] if self.linear else []) + parts, axis=-1)

    def jacobian(self, q):
        q = np.asarray(q, dtype=float)
        k = np.arange(1, self.order + 1)[:, None]
        kq = k * q[..., None, :]
        eye = np.eye(self.n)  # d/dq_j of a function of q_i alone is diagonal in (i, j)
        dsin = (k * np.cos(kq))[..., None] * eye  # (..., order, n, n)
        dcos = (-k * np.sin(kq))[..., None] * eye
        batch = q.shape[:-1]
        parts = [dsin.reshape(batch + (-1, self.n)), dcos.reshape(batch + (-1, self.n))]
        if self.linear:
            parts.insert(0, np.broadcast_to(eye, batch + (self.n, self.n)))
        return np.concatenate(parts, axis=-2)

    def spec(self) -> dict:
        return {"name": "fourier", "n": self.n, "order": self.order, "linear": self.linear}


BASES = ("linear", "polynomial", "fourier")


def axis_nodes(basis: Basis) -> int:
    """The fewest nodes per axis of a tensor rule on which D phi can have full rank: along q_j it
    spans 1 (linear), q_j^0..q_j^(degree - 1) (polynomial: degree), or 1, cos k q_j, sin k q_j
    (Fourier: 2 order + 1) functions of q_j, which k nodes determine only for k at least that
    many (1 for other bases)."""
    if isinstance(basis, Polynomial):
        return basis.degree
    if isinstance(basis, Fourier):
        return 2 * basis.order + 1
    return 1


def make_basis(name: str, n: int, degree: int = 2) -> Basis:
    """Basis by name: ``linear``, ``polynomial`` (of ``degree``), ``fourier`` (order ``degree``)."""
    if name == "linear":
        return Linear(n)
    if name == "polynomial":
        return Polynomial(n, degree)
    if name == "fourier":
        return Fourier(n, degree)
    raise ValueError(f"unknown basis {shown(name)}; choose one of {', '.join(BASES)}")


def from_spec(spec: dict) -> Basis:
    """Inverse of ``basis.spec()``."""
    spec = dict(spec)
    name = spec.pop("name", None)
    kinds = {"linear": Linear, "polynomial": Polynomial, "fourier": Fourier}
    if name not in kinds:
        raise ValueError(f"unknown basis {shown(name)} in spec; choose one of "
                         f"{', '.join(BASES)}")
    return kinds[name](**spec)


#: Ritz basis codes of the kernels (``basis[0]``; ``basis[1]`` is the Fourier order, ``basis[2]``
#: whether it keeps the linear terms)
BASIS_CODES = {"linear": 0, "polynomial": 1, "fourier": 2}


def compiled_basis(basis) -> tuple[np.ndarray, np.ndarray]:
    """(codes, exponents E) of a built-in basis for the kernels (E is (1, 1) unless
    polynomial)."""
    codes, E = np.zeros(3, dtype=np.int64), np.zeros((1, 1), dtype=np.int64)
    if isinstance(basis, Polynomial):
        codes[0], E = BASIS_CODES["polynomial"], basis.exponents.astype(np.int64)
    elif isinstance(basis, Fourier):
        codes[:] = BASIS_CODES["fourier"], basis.order, int(basis.linear)
    return codes, np.ascontiguousarray(E)
