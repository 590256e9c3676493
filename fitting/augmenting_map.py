"""The fitted augmenting kinematics h(q) = c^T phi(q) (eq. (20)) as a frozen, JSON-able value."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..inverses import extended_jacobian_inverse
from ..robots.validation import printable
from .bases import Basis, from_spec
from .files import load_json, write_atomic

SCHEMA = "ikgym.augmenting_map/1"
MAX_FILE_BYTES = 1 << 26  #: 64 MiB: a map file of 10^4 functions is well below


@dataclass(frozen=True, eq=False)
class AugmentingMap:
    """h: R^n -> R^s, h(q) = c^T phi(q) with c of shape (p, s).

    ``Dh(q)`` has shape ``(..., s, n)`` and plugs straight into
    :func:`ikgym.inverses.extended_jacobian_inverse` (see :meth:`inverse`).

    The paper's eq. (22) for the 3R, h(q) = 0.485 q1 - 0.064 q2 + 0.107 q3:

    >>> from ikgym.fitting import Linear
    >>> h = AugmentingMap(Linear(3), [0.485, -0.064, 0.107])
    >>> h.n, h.s, h.coefficients.shape
    (3, 1, (3, 1))
    >>> print(np.round(h.h([1.0, 1.0, 1.0]), 4))
    [0.528]
    >>> h.Dh([0.3, 0.4, 0.5])  # constant for the linear basis
    array([[ 0.485, -0.064,  0.107]])
    >>> from ikgym.robots import planar3r
    >>> q = np.array([0.3, 0.4, 0.5])
    >>> J = planar3r().jacobian(q)
    >>> X = h.inverse(J, q)  # J^E#: a right inverse of J that Dh annihilates
    >>> bool(np.allclose(J @ X, np.eye(2)) and np.allclose(h.Dh(q) @ X, 0.0))
    True
    >>> AugmentingMap.from_dict(h.to_dict()).coefficients.ravel()  # JSON round trip
    array([ 0.485, -0.064,  0.107])
    """

    basis: Basis
    coefficients: np.ndarray  #: c, shape (p, s)
    meta: dict = field(default_factory=dict)  #: provenance: robot, region, fit figures

    def __post_init__(self):
        c = np.array(self.coefficients, dtype=float)
        if c.ndim == 1:
            c = c[:, None]
        if c.ndim != 2 or c.shape[0] != self.basis.p:
            raise ValueError(
                f"coefficients must have shape ({self.basis.p}, s) for a basis of "
                f"{self.basis.p} functions, got shape {np.shape(self.coefficients)}"
            )
        if not np.all(np.isfinite(c)):
            raise ValueError("coefficients must be finite")
        c.setflags(write=False)
        object.__setattr__(self, "coefficients", c)

    @property
    def n(self) -> int:
        return self.basis.n

    @property
    def s(self) -> int:
        return self.coefficients.shape[1]

    def h(self, q) -> np.ndarray:
        """h(q), shape (..., s)."""
        return self.basis.values(q) @ self.coefficients

    def Dh(self, q) -> np.ndarray:
        """Dh(q) = c^T D phi(q), shape (..., s, n)."""
        return np.einsum("ps,...pn->...sn", self.coefficients, self.basis.jacobian(q))

    def inverse(self, J, q) -> np.ndarray:
        """The extended Jacobian inverse J^E#(q) of eq. (3) for this map."""
        return extended_jacobian_inverse(J, self.Dh(q))

    # -- JSON -------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        if not hasattr(self.basis, "spec"):
            raise ValueError(
                f"basis {type(self.basis).__name__} has no spec(); give it a spec() returning "
                f"a JSON-able dict to save the map"
            )
        return {"schema": SCHEMA, "basis": self.basis.spec(),
                "coefficients": self.coefficients.tolist(), "meta": self.meta}

    @classmethod
    def from_dict(cls, data: dict) -> AugmentingMap:
        """The map of :meth:`to_dict`'s output; anything malformed is a ValueError saying
        what (a map file is data)."""
        if not isinstance(data, dict):
            raise ValueError(f"an augmenting map must be a JSON object, got "
                             f"{type(data).__name__}")
        if data.get("schema") != SCHEMA:
            raise ValueError(f"not an augmenting map of schema {SCHEMA!r}: {data.get('schema')!r}")
        missing = [k for k in ("basis", "coefficients") if k not in data]
        if missing:
            raise ValueError(f"augmenting map lacks {' and '.join(missing)}")
        spec, meta = data["basis"], data.get("meta", {})
        if not isinstance(spec, dict) or not all(isinstance(k, str) for k in spec):
            raise ValueError(f"augmenting map basis must be an object such as "
                             f"{{\"name\": \"linear\", \"n\": 3}}, got {spec!r:.60}")
        if not isinstance(meta, dict):
            raise ValueError(f"augmenting map meta must be an object, got {type(meta).__name__}")
        try:
            basis = from_spec(spec)
        except TypeError:  # keywords the basis does not take
            raise ValueError(f"augmenting map basis has unknown or missing fields: "
                             f"{sorted(spec)!r}") from None
        except ValueError as err:  # a field of the basis: say which part of the file
            raise ValueError(f"augmenting map basis: {err}") from None
        try:
            c = np.asarray(data["coefficients"])
            if c.dtype.kind not in "iuf" or c.size == 0:
                raise TypeError
            c = c.astype(float)
        except (TypeError, ValueError):
            raise ValueError("augmenting map coefficients must be a list of numbers (or of "
                             "lists of numbers), one row per basis function") from None
        return cls(basis, c, meta)

    def save(self, path) -> Path:
        """Write JSON atomically (a crash never leaves a half-written file)."""
        return write_atomic(path, json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def load(cls, path) -> AugmentingMap:
        """The map saved at ``path``; a file that is not one is a ValueError naming it."""
        # read once, bounded (bytes, nesting, values) before parsing; a FIFO never blocks
        data = load_json(path, f"augmenting map {printable(str(path))}", MAX_FILE_BYTES)
        try:
            return cls.from_dict(data)
        except ValueError as err:
            raise ValueError(f"{str(path)!r}: {err}") from None
