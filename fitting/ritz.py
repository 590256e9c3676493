"""The Ritz method (paper Section 4.2): c* = Q^-1 R, with a report of how well it converged."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import LinAlgError, cho_factor, cho_solve

from ..inverses.checks import RCOND, regular_mask
from ..inverses.null_space import dynamically_consistent_frame
from ..robots import Manipulator
from . import quadrature
from .augmenting_map import AugmentingMap
from .bases import Basis, make_basis
from .exceptions import IllConditionedError
from .functional import approximation_error, integrands, ritz_matrices
from .regions import Box

#: condition number of Q above which c* is not trusted
MAX_CONDITION = 1e12


@dataclass(frozen=True)
class FitReport:
    """Outcome of :func:`fit`: the map and the figures that say how far to trust it."""

    map: AugmentingMap
    error: float  #: E(c*), eq. (21)
    relative_error: float  #: E(c*) / tr D: 0 is the DC inverse itself, 1 is no better than Dh = 0
    points: int  #: quadrature nodes of the final rule
    near_singular: int  #: nodes dropped because J was near-singular there
    seconds: float  #: wall time of the whole fit, refinements included
    quadrature_error: float  #: max |c*(final rule) - c*(previous, coarser rule)|
    condition: float  #: condition number of Q
    rule: str
    converged: bool = True  #: False if refinement hit max_points before reaching tol

    @property
    def coefficients(self) -> np.ndarray:
        return self.map.coefficients

    def to_dict(self) -> dict:
        c = self.coefficients
        return {
            "coefficients": (c[:, 0] if c.shape[1] == 1 else c).tolist(),
            "error": self.error,
            "relative_error": self.relative_error,
            "points": self.points,
            "near_singular": self.near_singular,
            "seconds": self.seconds,
            "quadrature_error": self.quadrature_error,
            "condition": self.condition,
            "rule": self.rule,
            "converged": self.converged,
            "basis": self.map.basis.spec() if hasattr(self.map.basis, "spec") else None,
        }

    def summary(self) -> str:
        c = self.coefficients
        terms = "\n".join(
            f"  h{j + 1}(q) = " + " ".join(f"{x:+.5f}*phi{i + 1}" for i, x in enumerate(c[:, j]))
            for j in range(c.shape[1])
        )
        return (
            f"{terms}\n"
            f"  E(c*) = {self.error:.6g}   E(c*)/D = {self.relative_error:.4f}\n"
            f"  {self.rule} rule, {self.points} points ({self.near_singular} near-singular "
            f"dropped), quadrature error ~ {self.quadrature_error:.1e}, cond(Q) = "
            f"{self.condition:.2e}, {self.seconds * 1e3:.1f} ms"
        )


def _solve(basis: Basis, robot: Manipulator, nodes, weights, rcond, orientation):
    ing = integrands(robot, nodes, rcond, orientation)
    regular = int(ing.regular.sum())
    if regular < basis.p:
        raise ValueError(
            f"too few quadrature points for the basis: {regular} regular points for "
            f"{basis.p} basis functions; ask for more points (at least {basis.p})"
        )
    Q, R, D = ritz_matrices(basis, ing, nodes, weights)
    cond = float(np.linalg.cond(Q))
    if not np.isfinite(cond) or cond > MAX_CONDITION:
        raise IllConditionedError(cond, basis.p)
    try:
        c = cho_solve(cho_factor(Q), R)
    except LinAlgError:
        raise IllConditionedError(cond, basis.p) from None
    return c, approximation_error(c, Q, R, D), float(np.trace(D)), len(nodes) - regular, cond


def _auto_rule(robot: Manipulator, region: Box, rcond: float, orientation: str) -> str:
    """Gauss-Legendre where the integrand of (14) is smooth, Sobol where it jumps.

    The echelon orientation of W flips sign across surfaces where its last component vanishes
    (on the PUMA box, not on the 3R's); a tensor Gauss rule converges slowly across such jumps,
    a scrambled Sobol rule does not care. A coarse probe tells which case holds. n > 4: Sobol.
    """
    if robot.n > 4:
        return "sobol"
    if orientation != "echelon":
        return "gauss"
    probe, _ = quadrature.sobol(region, 512, seed=1)
    probe = probe[regular_mask(robot.jacobian(probe), rcond)]
    J, M = robot.jacobian(probe), robot.inertia(probe)
    flips = dynamically_consistent_frame(J, M, rcond, "continuous")[1][..., -2:, 0] * \
        dynamically_consistent_frame(J, M, rcond, "echelon")[1][..., -2:, 0]
    return "sobol" if np.any(flips < 0) else "gauss"


def _refinements(rule: str, n: int, points: int | None, max_points: int):
    """Rule sizes, coarse to fine: nodes per axis (Gauss) or total points (Sobol). Given
    ``points``: that rule and a coarser one (for the error estimate); else a growing sequence."""
    if rule == "gauss":
        if points is not None:
            k = max(1, int(np.ceil(points ** (1 / n) - 1e-9)))
            yield from (max(1, k - 2), k)
            return
        k = 3
        while k**n <= max_points:
            yield k
            k = int(np.ceil(k * 1.25)) + 1
    else:
        if points is not None:
            yield from (max(1, points // 2), points)
            return
        N = 256
        while N <= max_points:
            yield N
            N *= 2


def fit(
    robot: Manipulator,
    basis: Basis | str = "linear",
    region: Box | None = None,
    *,
    degree: int = 2,
    points: int | None = None,
    rule: str = "auto",
    tol: float = 1e-6,
    max_points: int = 200_000,
    rcond: float = RCOND,
    seed: int = 0,
    orientation: str | None = None,
) -> FitReport:
    """Fit h(q) = c^T phi(q) minimising the approximation error (14) over ``region``.

    ``basis`` is a basis object or a name (``linear``, ``polynomial`` and ``fourier``, the last two
    of ``degree``); ``region`` defaults to the paper's (0, pi/2)^n. With ``points`` the rule has
    about that many nodes and the quadrature error is estimated against a coarser rule; without,
    the rule is refined until the coefficients change by less than ``tol``.

    ``rule`` is ``"gauss"``, ``"sobol"`` or ``"auto"`` (Gauss for a smooth integrand and
    n <= 4, else Sobol). ``orientation`` is the sign convention of W in eq. (14) (see
    ``null_space_basis``); the default is the paper's ``"echelon"`` for s = 1 (it reproduces
    eq. (24)) and ``"continuous"`` for s > 1.
    """
    t0 = time.perf_counter()
    if isinstance(basis, str):
        basis = make_basis(basis, robot.n, degree)
    if basis.n != robot.n:
        raise ValueError(f"basis is for n = {basis.n} joints but the robot has n = {robot.n}")
    if orientation is None:
        orientation = "echelon" if robot.s == 1 else "continuous"
    region = Box.cube(robot.n) if region is None else region
    if region.n != robot.n:
        raise ValueError(f"region has {region.n} joints but the robot has n = {robot.n}")
    if rule == "auto":
        rule = _auto_rule(robot, region, rcond, orientation)
    if rule not in quadrature.RULES:
        raise ValueError(f"unknown quadrature rule {rule!r}; choose one of "
                         f"{', '.join(quadrature.RULES)}")
    if points is not None and (isinstance(points, bool) or int(points) != points or points < 1):
        raise ValueError(f"points must be a positive integer, got {points!r}")
    if not (tol > 0):
        raise ValueError(f"tol must be positive, got {tol!r}")

    previous, change, result = None, np.inf, None
    for size in _refinements(rule, robot.n, points, max_points):
        nodes, weights = (quadrature.gauss_legendre(region, size) if rule == "gauss"
                          else quadrature.sobol(region, size, seed))
        if len(nodes) < basis.p and previous is None:
            continue  # coarse rule cannot determine c; go finer
        result = (*_solve(basis, robot, nodes, weights, rcond, orientation), len(nodes))
        if previous is not None:
            change = float(np.max(np.abs(result[0] - previous)))
            if points is None and change < tol:
                break
        previous = result[0]
    if result is None:
        raise ValueError(
            f"too few quadrature points for the basis: {basis.p} basis functions need at "
            f"least {basis.p} points; ask for more points"
        )
    c, error, trace_d, dropped, cond, n_nodes = result
    converged = points is not None or change < tol
    if not converged:
        warnings.warn(
            f"Ritz fit not converged: the coefficients still changed by {change:.1e} > tol = "
            f"{tol:.1e} at {n_nodes} points (max_points = {max_points}); raise max_points or "
            f"tol, or use rule='sobol'", RuntimeWarning, stacklevel=2)
    meta = {"robot": repr(robot), "region": region.to_dict(), "orientation": orientation}
    return FitReport(
        map=AugmentingMap(basis, c, meta),
        error=error,
        relative_error=error / trace_d,
        points=n_nodes,
        near_singular=dropped,
        seconds=time.perf_counter() - t0,
        quadrature_error=change,
        condition=cond,
        rule=rule,
        converged=converged,
    )
