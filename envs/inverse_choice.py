"""The Jacobian inverse as a policy component: one small class per inverse, all batched.

Every inverse has the same few methods over a batch of rows (leading axis; one unbatched row is
accepted too): :meth:`~Inverse.matrix` J#(q), :meth:`~Inverse.velocity` J# v plus what the action
adds, :meth:`~Inverse.null_torque` (I - J^T J#^T)(Gamma_0 + ...), :meth:`~Inverse.leakage` the
paper's delta, and ``action_dim`` / ``action_meaning``. The arithmetic is the inner loop's (one or
two LAPACK calls for the whole batch); rows where the result blows up go through the validated
``ikgym.inverses`` functions, which either give the value or say why the row is singular. With
``errors=None`` such a row raises; given a dict, its message is stored under the row index and
the row's value is zero (the env then ends that row's episode).
"""

from __future__ import annotations

import os

import numpy as np

from ..fitting import AugmentingMap, Linear, fit
from ..fitting.bases import BASES
from ..inverses import (
    CONDITION_FLOOR,
    InverseError,
    conditioning,
    damped_least_squares,
    dynamically_consistent_inverse,
    extended_jacobian_inverse,
    full_row_rank,
    pseudo_inverse,
    transpose,
)
from ..robots import Manipulator
from ..robots.validation import choice, positive, positive_int, shown

INVERSES = ("ej", "dc", "pinv", "dls", "blend")
#: |J#| entries from this bound on count as blown up and are re-derived by the validated path
BLOW_UP = 1e6


def _safe(fn, *args) -> np.ndarray:
    """fn(*args) over the batch (np.linalg.solve or inv); exactly singular rows become NaN."""
    try:
        return fn(*args)
    except np.linalg.LinAlgError:
        out = []
        for row in zip(*args, strict=True):
            try:
                out.append(fn(*row))
            except np.linalg.LinAlgError:
                out.append(np.full(np.shape(row[-1]), np.nan))  # solve: B's, inv: A's
        return np.stack(out)


def _repair(value: np.ndarray, bad: np.ndarray, checked, errors: dict | None) -> np.ndarray:
    """Rows ``bad`` of ``value`` replaced by ``checked(i)``; an InverseError is raised or kept in
    ``errors`` (row i then holds zeros)."""
    for i in np.flatnonzero(bad):
        try:
            value[i] = checked(i)
        except InverseError as err:
            if errors is None:
                raise
            errors.setdefault(int(i), str(err))
            value[i] = 0.0
    return value


def _rows(*arrays):
    """Arrays with a leading batch axis (added to unbatched input) and whether it was added."""
    single = np.ndim(arrays[0]) == 1
    out = [None if a is None else np.asarray(a, dtype=float) for a in arrays]
    if single:
        out = [None if a is None else a[None] for a in out]
    return single, out


class Inverse:
    """J#(q) steered by a normalised action a in [-1, 1]^action_dim; the zero action is the
    plain inverse. Subclasses give ``_fast`` (the batched formula) and ``_checked`` (the
    validated ``ikgym.inverses`` function for one row)."""

    name = ""
    needs_mass = False  #: whether J# depends on M(q)
    action_meaning = "a null-space velocity (kinematic) or torque (dynamic), null_scale a"

    def __init__(self, robot: Manipulator, null_scale: float = 1.0):
        self.robot = robot
        self.null_scale = positive(null_scale, "null_scale")
        self.action_dim = robot.n

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.robot!r})"

    def _fast(self, q, J, M, a) -> np.ndarray:
        raise NotImplementedError

    def conditioned(self, q, J, a) -> tuple[str, np.ndarray] | None:
        """(name, A): the matrix whose :func:`~ikgym.inverses.conditioning` decides whether a
        row is singular for this inverse (J; [J; Dh] for "ej"), None where none is (DLS)."""
        return "J", J

    def _singular_rows(self, q, J, a, errors: dict | None) -> np.ndarray:
        """Rows whose conditioning is below CONDITION_FLOOR: raised, or kept in ``errors``."""
        which = self.conditioned(q, J, a)
        if which is None:
            return np.zeros(len(J), dtype=bool)
        name, A = which
        c = conditioning(A)
        low = ~(c >= CONDITION_FLOOR)
        for i in np.flatnonzero(low):
            message = (f"{name} is singular for inverse {self.name!r} at q = "
                       f"{np.round(q[i], 6).tolist()}: det(A A^T) / prod of squared row norms = "
                       f"{c[i]:.3e} < {CONDITION_FLOOR:.0e}")
            if errors is None:
                raise InverseError(message)
            errors.setdefault(int(i), message)
        return low

    def _checked(self, q, J, M, a) -> np.ndarray:
        raise NotImplementedError

    def matrix(self, q, J, M, a, errors: dict | None = None) -> np.ndarray:
        """J#(q), shape (..., n, m)."""
        single, (q, J, M, a) = _rows(q, J, M, a)
        if M is None and self.needs_mass:
            M = self.robot.inertia(q)
        low = self._singular_rows(q, J, a, errors)
        Jinv = self._fast(q, J, M, a)
        with np.errstate(invalid="ignore"):
            bad = ~(np.abs(Jinv).max(axis=(-2, -1)) < BLOW_UP)  # also catches NaN
        Jinv[low] = 0.0
        bad &= ~low
        if bad.any():
            Jinv = _repair(Jinv, bad, lambda i: self._checked(
                q[i], J[i], None if M is None else M[i], a[i]), errors)
        return Jinv[0] if single else Jinv

    def velocity(self, q, J, v, a, M=None, errors: dict | None = None) -> np.ndarray:
        """Joint velocity for task velocity v: J# v + null_scale (I - J# J) a."""
        single, (q, J, v, a, M) = _rows(q, J, v, a, M)
        Jinv = self.matrix(q, J, M, a, errors)
        qd = (Jinv @ v[..., None])[..., 0]
        qd += self.null_scale * (a - (Jinv @ (J @ a[..., None]))[..., 0])
        return qd[0] if single else qd

    def null_torque(self, J, Jinv, gamma0, a) -> np.ndarray:
        """(I - J^T J#^T)(Gamma_0 + null_scale a): the action adds a null-space torque."""
        return self._project(J, Jinv, gamma0 + self.null_scale * np.asarray(a, dtype=float))

    @staticmethod
    def _project(J, Jinv, g):
        return g - (transpose(J) @ (transpose(Jinv) @ g[..., None]))[..., 0]

    def leakage(self, q, J, M, a, errors: dict | None = None) -> np.ndarray:
        """The paper's delta = |J M^-1 (I - J^T J#^T)|_F^2 of the inverse in use, shape (...)."""
        single, (q, J, M, a) = _rows(q, J, M, a)
        Jinv = self.matrix(q, J, M, a, errors)
        JMinv = transpose(np.linalg.solve(M, transpose(J)))
        delta = np.sum((JMinv - (JMinv @ transpose(J)) @ transpose(Jinv)) ** 2, axis=(-2, -1))
        return delta[0] if single else delta


class PseudoInverse(Inverse):
    """J^P# = J^T (J J^T)^-1."""

    name = "pinv"

    def _fast(self, q, J, M, a):
        return transpose(_safe(np.linalg.solve, J @ transpose(J), J))

    def _checked(self, q, J, M, a):
        return pseudo_inverse(J)


class DynamicallyConsistent(Inverse):
    """J^DC# = M^-1 J^T (J M^-1 J^T)^-1 (zero leakage)."""

    name, needs_mass = "dc", True

    def _fast(self, q, J, M, a):
        MinvJt = np.linalg.solve(M, transpose(J))
        return transpose(_safe(np.linalg.solve, J @ MinvJt, transpose(MinvJt)))

    def _checked(self, q, J, M, a):
        return dynamically_consistent_inverse(J, M)


class DampedLeastSquares(Inverse):
    """J^T (J J^T + damping^2 I)^-1: defined everywhere, not a right inverse."""

    name = "dls"

    def __init__(self, robot: Manipulator, null_scale: float = 1.0, damping: float = 0.05):
        super().__init__(robot, null_scale)
        self.damping = positive(damping, "damping")

    def _fast(self, q, J, M, a):
        return damped_least_squares(J, self.damping)

    def conditioned(self, q, J, a):
        return None  # defined everywhere


#: in-process cache of fitted Ritz maps: (robot identity, basis, degree, tol) -> AugmentingMap
_RITZ_MAPS: dict[tuple, AugmentingMap] = {}


def ritz_map_for(robot: Manipulator, basis: str = "linear", degree: int = 2,
                 tol: float = 1e-4) -> AugmentingMap:
    """The Ritz baseline fitted over the paper's region (default rule), once per process for
    each robot model (keyed by its type and repr, which name every parameter); the registered
    envs' defaults come fitted with the package (:mod:`~.baselines`)."""
    choice(basis, "basis", BASES)  # a name and an integer: the key must be hashable
    degree = positive_int(degree, "degree")
    key = (type(robot).__module__, type(robot).__qualname__, repr(robot), basis, degree, tol)
    if key not in _RITZ_MAPS:
        from .baselines import shipped

        _RITZ_MAPS[key] = (shipped(robot, basis, degree, tol)
                           or fit(robot, basis, degree=degree, tol=tol).map)
    return _RITZ_MAPS[key]


class ExtendedJacobian(Inverse):
    """J^E# = [J; Dh]^-1 restricted to its first m columns, h(q) = (c* + residual_scale a)^T
    phi(q), c* the Ritz baseline; any action keeps J# an extended (repeatable) inverse."""

    name = "ej"
    action_meaning = "a residual on the Ritz coefficients, c = c* + residual_scale a"

    def __init__(self, robot: Manipulator, ritz_map: AugmentingMap | str | None = None,
                 residual_scale: float = 0.1, basis: str = "linear", degree: int = 2):
        super().__init__(robot)
        self.residual_scale = positive(residual_scale, "residual_scale")
        if isinstance(ritz_map, (str, os.PathLike)):
            ritz_map = AugmentingMap.load(ritz_map)
        if ritz_map is not None and not isinstance(ritz_map, AugmentingMap):
            raise ValueError(f"ritz_map must be an AugmentingMap, the path of one saved as JSON "
                             f"or None (the fitted baseline), got {shown(ritz_map)}")
        self.map = ritz_map if ritz_map is not None else ritz_map_for(robot, basis, degree)
        if self.map.n != robot.n or self.map.s != robot.s:
            raise ValueError(f"ritz_map is for n = {self.map.n}, s = {self.map.s}; the robot "
                             f"has n = {robot.n}, s = {robot.s}")
        self.action_dim = self.map.coefficients.size

    def coefficients(self, a) -> np.ndarray:
        """c* + residual_scale a, shape (..., p, s)."""
        a = np.asarray(a, dtype=float)
        return self.map.coefficients + self.residual_scale * a.reshape(
            a.shape[:-1] + self.map.coefficients.shape)

    def Dh(self, q, a) -> np.ndarray:
        """Dh(q) = c^T D phi(q), shape (..., s, n); constant in q for the linear basis."""
        c = self.coefficients(a)
        if isinstance(self.map.basis, Linear):
            return transpose(c)
        return transpose(c) @ self.map.basis.jacobian(q)

    def conditioned(self, q, J, a):
        return "extended Jacobian [J; Dh]", np.concatenate([J, self.Dh(q, a)], axis=-2)

    def _fast(self, q, J, M, a):
        Jbar = np.concatenate([J, self.Dh(q, a)], axis=-2)
        return _safe(np.linalg.inv, Jbar)[..., : self.robot.m]

    def _checked(self, q, J, M, a):
        return extended_jacobian_inverse(J, self.Dh(q, a))

    def velocity(self, q, J, v, a, M=None, errors: dict | None = None) -> np.ndarray:
        """[J; Dh] q' = [v; 0]: one solve for the batch, no inverse formed."""
        single, (q, J, v, a) = _rows(q, J, v, a)
        low = self._singular_rows(q, J, a, errors)
        Jbar = np.concatenate([J, self.Dh(q, a)], axis=-2)
        rhs = np.concatenate([v, np.zeros(v.shape[:-1] + (self.robot.s,))], axis=-1)
        qd = _safe(np.linalg.solve, Jbar, rhs[..., None])[..., 0]
        with np.errstate(invalid="ignore"):
            bad = ~(np.sum(qd * qd, axis=-1) < 1e12) & ~low  # also catches NaN: then say why
        qd[low] = 0.0
        if bad.any():
            def checked(i):
                full_row_rank(Jbar[i], "extended Jacobian [J; Dh]")
                if not np.all(np.isfinite(qd[i])):
                    return extended_jacobian_inverse(J[i], Jbar[i, self.robot.m:]) @ v[i]
                return qd[i]
            qd = _repair(qd, bad, checked, errors)
        return qd[0] if single else qd

    def null_torque(self, J, Jinv, gamma0, a) -> np.ndarray:
        """(I - J^T J#^T) Gamma_0: the action acts through J# only."""
        return self._project(J, Jinv, np.asarray(gamma0, dtype=float))


class Blend(Inverse):
    """J# = (1 - w) J1# + w J2#, a convex combination of two right inverses (still a right
    inverse), with the weight w = (1 + a) / 2 in [0, 1] set by the one-entry action; a = 0 is
    the even mix."""

    name = "blend"
    action_meaning = "the weight w = (1 + a) / 2 of the second inverse"

    def __init__(self, robot: Manipulator, first: Inverse, second: Inverse):
        super().__init__(robot)
        self.first, self.second = first, second
        self.needs_mass = first.needs_mass or second.needs_mass
        self.action_dim = 1
        self._zero = [np.zeros(first.action_dim), np.zeros(second.action_dim)]

    def __repr__(self) -> str:
        return f"Blend({self.first!r}, {self.second!r})"

    def matrix(self, q, J, M, a, errors: dict | None = None) -> np.ndarray:
        w = (1.0 + np.asarray(a, dtype=float)[..., :1, None]) / 2
        shape = np.shape(q)[:-1]
        J1 = self.first.matrix(q, J, M, np.broadcast_to(self._zero[0], shape + (
            self.first.action_dim,)), errors)
        J2 = self.second.matrix(q, J, M, np.broadcast_to(self._zero[1], shape + (
            self.second.action_dim,)), errors)
        return (1 - w) * J1 + w * J2

    def velocity(self, q, J, v, a, M=None, errors: dict | None = None) -> np.ndarray:
        return (self.matrix(q, J, M, a, errors) @ np.asarray(v, dtype=float)[..., None])[..., 0]

    def null_torque(self, J, Jinv, gamma0, a) -> np.ndarray:
        return self._project(J, Jinv, np.asarray(gamma0, dtype=float))


#: the inverses the compiled kernels know (any other Inverse runs on the numpy path)
BUILT_IN = (PseudoInverse, DynamicallyConsistent, DampedLeastSquares, ExtendedJacobian, Blend)


def make_inverse(name: str | Inverse, robot: Manipulator,
                 ritz_map: AugmentingMap | str | None = None, residual_scale: float = 0.1,
                 null_scale: float = 1.0, damping: float = 0.05, basis: str = "linear",
                 degree: int = 2, blend: tuple = ("pinv", "dc")) -> Inverse:
    """The inverse called ``name`` (one of :data:`INVERSES`) for ``robot``, or ``name`` itself
    where it is an :class:`Inverse` made for a robot of the same n and m (an outside method's,
    e.g. :class:`ikgym.benchmarks.protocol.method.MethodInverse`)."""
    if isinstance(name, Inverse):
        if (name.robot.n, name.robot.m) != (robot.n, robot.m):
            raise ValueError(f"the inverse {name!r} is for n = {name.robot.n}, m = "
                             f"{name.robot.m}; the env's robot has n = {robot.n}, m = {robot.m}")
        return name
    choice(name, "inverse", INVERSES)
    positive(residual_scale, "residual_scale")
    positive(null_scale, "null_scale")
    positive(damping, "damping")
    if name == "ej":
        return ExtendedJacobian(robot, ritz_map, residual_scale, basis, degree)
    if name == "dls":
        return DampedLeastSquares(robot, null_scale, damping)
    if name == "blend":
        if (not isinstance(blend, (tuple, list)) or len(blend) != 2
                or not all(isinstance(b, str) and b in ("ej", "dc", "pinv") for b in blend)):
            raise ValueError(f"blend must name two right inverses out of ej, dc, pinv, got "
                             f"{shown(blend)}")
        return Blend(robot, *(make_inverse(b, robot, ritz_map, residual_scale, null_scale,
                                           damping, basis, degree) for b in blend))
    return {"pinv": PseudoInverse, "dc": DynamicallyConsistent}[name](robot, null_scale)


#: the former name of :func:`make_inverse`
InverseChoice = make_inverse


#: inverse codes of the kernel
CODES = {"ej": 0, "pinv": 1, "dc": 2, "dls": 3, "blend": 4}
#: the blend's code: its two parts' codes follow it in the kernels' ``codes``
BLEND = CODES["blend"]


def inverse_codes(inverse) -> np.ndarray:
    """The kernels' ``codes`` of an :class:`~ikgym.envs.inverse_choice.Inverse`: [its code,
    the blend's first part, its second part] (-1, -1 for one that is no blend)."""
    first, second = getattr(inverse, "first", None), getattr(inverse, "second", None)
    parts = (-1, -1) if first is None or second is None else (CODES[first.name],
                                                              CODES[second.name])
    return np.array((CODES[inverse.name],) + parts, dtype=np.int64)
