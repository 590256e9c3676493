"""The Ritz method (paper Section 4.2): c* = Q^-1 R, with a report of how well it converged."""

from __future__ import annotations

import itertools
import math
import os
import sys
import time
import warnings
from dataclasses import dataclass

import numpy as np

from ..inverses import RCOND, dynamically_consistent_frame, regular_mask
from ..inverses.null_space import procrustes_rotation
from ..robots import Manipulator, positive_int
from ..robots.validation import finite_number, shown
from . import quadrature
from .augmenting_map import AugmentingMap
from .bases import Basis, axis_nodes, make_basis
from .exceptions import IllConditionedError
from .functional import approximation_error, integrands, ritz_matrices
from .regions import Box

#: condition number of Q above which c* is not trusted
MAX_CONDITION = 1e12
#: default coefficient tolerance per rule: the Gauss and Duffy rules converge spectrally; Sobol's
#: error falls only like 1/N, so 1e-6 would need ~10^6 points (figures: README, Quick start)
DEFAULT_TOL = {"gauss": 1e-6, "duffy": 1e-6, "sobol": 1e-5}
#: orientations of W in eq. (14): null_space_basis's, and the fit's frame-free one
FIT_ORIENTATIONS = ("echelon", "continuous", "invariant")
#: alternating steps (align W to Dh, re-solve c) of the invariant functional, at most
MAX_ALIGN = 200
#: past steps the Anderson mixing of the alternation combines
ALIGN_MEMORY = 6
#: memory a fit's quadrature may take at most: 4 GiB, or half the machine's if that is less
MEMORY_BUDGET = 4 << 30


def _count(value, name: str) -> int:
    """A number of points: an integer >= 1 (``positive_int``), as ``int``."""
    try:
        return positive_int(value, name)
    except ValueError:
        raise ValueError(f"{name} must be a positive integer, got {shown(value)}") from None


def memory_budget() -> int:
    try:
        return min(MEMORY_BUDGET, os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2)
    except (ValueError, OSError, AttributeError):
        return MEMORY_BUDGET


def bytes_per_node(p: int, n: int) -> int:
    """Floats alive per quadrature node in one solve: D phi and D phi P (p x n each, and the
    basis's own temporaries), J, M, P, W and the inverses' work arrays (~12 n x n), 8 bytes
    each."""
    return 8 * (6 * p * n + 12 * n * n + 64)


def point_limit(p: int, n: int) -> int:
    """Most quadrature nodes a rule of a fit of ``p`` basis functions in ``n`` joints may have
    (half the memory budget: a margin for the temporaries ``bytes_per_node`` leaves out)."""
    return max(1, memory_budget() // (2 * bytes_per_node(p, n)))


#: most work a fit may take, in multiply-adds of :func:`rule_work` summed over its rules: about
#: a minute at the 1.5e9 a second that one core reaches on the paper's fits
MAX_WORK = 1e11
#: multiply-adds a product streamed from memory (the alignment's, over all nodes) costs per one
#: done in cache (the BLAS-3 assembly of Q), as measured on the frame alignment
STREAMED = 16


def rule_work(p: int, n: int, s: int, nodes: int, invariant: bool) -> float:
    """Multiply-adds of one solve of eq. (21) on a rule of ``nodes`` nodes, at most:

    * per node, the model pass and the inverses (~256 n^3) and D phi P^DC D phi^T (n p (p + n));
    * per rule, cond(Q) and its Cholesky factor (~4 p^3);
    * for the invariant functional, :data:`MAX_ALIGN` alternating steps (:func:`align_work`).
    """
    work = float(nodes * (256 * n**3 + n * p * (p + n)) + 4 * p**3)
    if invariant:
        work += MAX_ALIGN * align_work(p, s, nodes)
    return work


def align_work(p: int, s: int, nodes: int) -> float:
    """Multiply-adds of one step of :func:`_invariant`: three streamed products over the
    (N s, p) array G (X = G^T c, R = A R(q)) and three with Q (Q c, Q^-1 R), and the Procrustes
    rotation at every node (an s x s SVD, ~256 s^3)."""
    return float(STREAMED * 3 * s * p * (nodes + p) + 256 * s**3 * nodes)


@dataclass(frozen=True)
class FitReport:
    """Outcome of :func:`fit`: the map and the figures that say how far to trust it."""

    map: AugmentingMap
    error: float  #: E(c*), eq. (21)
    relative_error: float  #: E(c*) / tr D: 0 is the DC inverse itself, 1 is no better than Dh = 0
    points: int  #: quadrature nodes of the final rule
    near_singular: int  #: nodes dropped because J was near-singular there
    seconds: float  #: wall time of the whole fit, refinements included
    quadrature_error: float  #: ``max |c*(final rule) - c*(previous, coarser rule)|``
    condition: float  #: condition number of Q
    rule: str
    converged: bool = True  #: False if refinement hit max_points before reaching tol

    @property
    def coefficients(self) -> np.ndarray:
        return self.map.coefficients

    def to_dict(self) -> dict:
        """JSON-able figures; ``coefficients`` is always the (p, s) nested list of c*."""
        return {
            "coefficients": self.coefficients.tolist(),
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


def _solve(basis: Basis, robot: Manipulator, nodes, weights, rcond, orientation,
           weight="inertia", start=None,
           advance=lambda work: None) -> tuple[np.ndarray, float, float, int, float]:
    """c of eq. (21) on one rule, with its error E(c), tr D, the dropped nodes and cond Q.
    ``advance(work)`` is told the multiply-adds done (:func:`rule_work`), step by step."""
    ing = integrands(robot, nodes, rcond, orientation, weight)
    regular = int(ing.regular.sum())
    if regular < basis.p:
        raise ValueError(
            f"too few quadrature points for the basis: {regular} of the rule's {len(nodes)} "
            f"nodes are regular (J is near-singular at the others), fewer than the {basis.p} "
            f"basis functions; ask for more points, or a region away from the singularity")
    Dphi = basis.jacobian(nodes[ing.regular])  # (N, p, n), the same for every step below
    Q, R, D = ritz_matrices(basis, ing, nodes, weights, Dphi)
    cond = float(np.linalg.cond(Q))
    if not np.isfinite(cond) or cond > MAX_CONDITION:
        raise IllConditionedError(cond, basis.p)
    from scipy.linalg import LinAlgError, cho_factor, cho_solve  # here: an env's import skips it

    try:
        factor = cho_factor(Q)
    except LinAlgError:
        raise IllConditionedError(cond, basis.p) from None
    c = cho_solve(factor, R)
    advance(rule_work(basis.p, robot.n, ing.W.shape[-1], len(nodes), False))
    if orientation == "invariant":
        c, R = _invariant(basis, ing, nodes, weights, factor, c if start is None else start,
                          Dphi, advance)
        c, R = _gauge(c, R, Q)
    return c, approximation_error(c, Q, R, D), float(np.trace(D)), len(nodes) - regular, cond


def _invariant(basis, ing, nodes, weights, factor, c, Dphi=None, advance=lambda work: None):
    """Minimise (14) over c and over the frame W -> W R(q), R(q) orthogonal, alternately.

    Only R of eq. (21) depends on the frame; for fixed c the best frame at each node is the one
    aligned to Dh (``inverses.aligned_to``), for a fixed frame the best c is Q^-1 R. Each step
    lowers E, and the limit depends on W only through W W^T: the functional is
    E*(c) = int tr(Dh P Dh^T) - 2 ||Dh W||_* + s, ||.||_* the nuclear norm, the same for every
    choice of W. E*(c A) = E*(c) for A orthogonal (s x s), as J^E# is the same for Dh and A Dh.

    The alternation c <- Q^-1 R(c) lowers E* at every step but converges linearly and slowly
    (a rate of ~0.9 a step on the 4R: 150-220 steps to 1e-12). Anderson mixing of the last
    :data:`ALIGN_MEMORY` steps extrapolates from them; a mixed step is kept only where it lowers
    E* (else the plain step, which always does, and the memory restarts), so the iteration keeps
    the alternation's descent and reaches its fixed point in ~25-40 steps. ``Dphi`` (D phi at the
    regular nodes) is computed once for all steps; ``advance(work)`` is told each step's
    multiply-adds (:func:`align_work`).
    """
    Dphi = basis.jacobian(nodes[ing.regular]) if Dphi is None else Dphi
    Q = _factor_product(factor)
    # every aligned frame is W R(q) (R = procrustes_rotation(Dh W), Dh W = c^T D phi W), so the
    # steps need only G = D phi W (N, p, s): X^T = G^T c, and R(c) = int G R(q) m dq, both one
    # matrix product over the nodes
    from scipy.linalg import cho_solve

    G = Dphi @ ing.W
    N, p, s = G.shape
    Gt = np.ascontiguousarray(np.swapaxes(G, 1, 2)).reshape(N * s, p)  # rows (k, j): G[k, :, j]
    wm = weights[ing.regular] * ing.m
    A = np.ascontiguousarray(np.swapaxes(wm[:, None, None] * G, 0, 1)).reshape(p, N * s)

    def rhs(c):
        Rq = procrustes_rotation(np.swapaxes((Gt @ c).reshape(N, s, s), 1, 2))  # X = c^T G
        return A @ Rq.reshape(N * s, s)

    def energy(c, R):  # E*(c) - tr D
        return float(np.sum(c * (Q @ c)) - 2 * np.sum(c * R))

    x, R = c, rhs(c)
    e = energy(x, R)
    X: list[np.ndarray] = []  # past iterates, flattened
    F: list[np.ndarray] = []  # and their residuals Q^-1 R(x) - x
    for _ in range(MAX_ALIGN):
        advance(align_work(p, s, N))
        g = cho_solve(factor, R)
        f = g - x
        if np.max(np.abs(f)) <= 1e-12 * np.max(np.abs(g)):
            return g, rhs(g)
        X, F = [*X[-ALIGN_MEMORY:], x.ravel()], [*F[-ALIGN_MEMORY:], f.ravel()]
        step = g
        if len(X) > 1:
            dX, dF = np.diff(X, axis=0).T, np.diff(F, axis=0).T
            gamma = np.linalg.lstsq(dF, f.ravel(), rcond=None)[0]
            step = g - ((dX + dF) @ gamma).reshape(g.shape)
        R_step = rhs(step)
        e_step = energy(step, R_step)
        if step is not g and not e_step <= e:  # the mixed step went uphill: plain step
            step, X, F = g, [], []
            R_step = rhs(g)
            e_step = energy(g, R_step)
        x, R, e = step, R_step, e_step
    return x, R


def _factor_product(factor) -> np.ndarray:
    """Q from its Cholesky factor (scipy's cho_factor)."""
    c, lower = factor
    L = np.tril(c) if lower else np.triu(c).T
    return L @ L.T


def _gauge(c, R, Q):
    """The representative c A (A orthogonal) of the invariant minimiser's orbit with c^T Q c
    diagonal, decreasing, and the largest entry of each column positive (c A and c give the
    same J^E#; the gauge makes fits on two rules comparable)."""
    _, A = np.linalg.eigh(c.T @ Q @ c)
    A = A[:, ::-1]
    cA = c @ A
    big = np.argmax(np.abs(cA), axis=0)
    A = A * np.sign(cA[big, np.arange(cA.shape[1])])
    return c @ A, R @ A


def default_region(robot: Manipulator) -> Box:
    """The robot's joint-limit box, or the paper's (0, pi/2)^n for robots without limits."""
    if robot.joint_limits is None:
        return Box.cube(robot.n)
    lo, hi = robot.joint_limits
    return Box(tuple(lo), tuple(hi))


def within_limits(robot: Manipulator, region: Box) -> None:
    """ValueError if ``region`` leaves the robot's joint limits (where it has them)."""
    if robot.joint_limits is None:
        return
    lo, hi = robot.joint_limits
    lo_r, hi_r = np.asarray(region.lo), np.asarray(region.hi)
    out = np.flatnonzero((lo_r < lo - 1e-12) | (hi_r > hi + 1e-12))
    if out.size:
        i = int(out[0])
        raise ValueError(f"region leaves the joint limits on joint {i + 1}: ({region.lo[i]:.4g}, "
                         f"{region.hi[i]:.4g}) is not inside ({lo[i]:.4g}, {hi[i]:.4g}); pass a "
                         f"region inside robot.joint_limits (or region=None for all of it)")


#: sigma_min / sigma_max of J below which a probe of :func:`singular_edge` counts as singular
EDGE_RCOND = 1e-6
#: most joints of a singular face :func:`singular_edge` looks for (the probes grow like
#: C(n, d) 2^d; the automatic rule uses Duffy for n <= 4 only, where d <= 3 is all there is)
MAX_FACE = 3


def _probe(region: Box, count: int, seed: int) -> np.ndarray:
    """``count`` uniform random points of the box: a probe needs no low discrepancy, and the
    Sobol rule's scipy.stats (1 s to import) would load with every env that fits its map."""
    lo, hi = np.asarray(region.lo), np.asarray(region.hi)
    return lo + (hi - lo) * np.random.default_rng(seed).random((count, len(lo)))


def singular_edge(robot: Manipulator, region: Box):
    """A face of the box on which J is singular: ((a, b, ...), (upper_a, upper_b, ...)) or None.

    Probes every set of d = 2, ..., min(n - 1, :data:`MAX_FACE`) joints at each corner of their
    face (smallest sets first), with the other joints at a few random points: the face counts
    when sigma_min / sigma_max < ``EDGE_RCOND`` (1e-6) at all of them (the 3R's q2 = q3 = 0 on
    (0, pi/2)^3, and the planar 4R's q2 = q3 = q4 = 0: all links aligned, whatever q1).
    """
    n = robot.n
    lo, hi = np.asarray(region.lo), np.asarray(region.hi)
    probe = _probe(region, 8, seed=2)
    for d in range(2, min(n - 1, MAX_FACE) + 1):
        for axes in itertools.combinations(range(n), d):
            for corner in itertools.product((False, True), repeat=d):
                q = probe.copy()
                for a, up in zip(axes, corner, strict=True):
                    q[:, a] = hi[a] if up else lo[a]
                if not np.any(regular_mask(robot.jacobian(q), EDGE_RCOND)):
                    return axes, corner
    return None


def _auto_rule(robot: Manipulator, region: Box, rcond: float, orientation: str):
    """Sobol where the integrand of (14) jumps, Duffy-Gauss along a singular edge, else Gauss.

    The echelon orientation of W flips sign across surfaces where its last component vanishes
    (on the PUMA box, not on the 3R's); a tensor Gauss rule converges slowly across such jumps,
    a scrambled Sobol rule does not care. Along an edge where J is singular the integrand is
    bounded but not smooth and plain Gauss converges only algebraically; the Duffy rule restores
    spectral convergence. n > 4: Sobol. Returns the rule and the singular edge (or None).
    """
    if robot.n > 4:
        return "sobol", None
    if orientation == "echelon":
        probe = _probe(region, 128, seed=1)
        probe = probe[regular_mask(robot.jacobian(probe), rcond)]
        if not len(probe):
            raise ValueError(f"J is near-singular (sigma_min / sigma_max < rcond = {rcond:g}) "
                             f"at every probe of the region {region.to_dict()}; fit over a "
                             f"region where the arm is not singular")
        J, M = robot.jacobian(probe), robot.inertia(probe)
        flips = dynamically_consistent_frame(J, M, rcond, "continuous").W[..., -2:, 0] * \
            dynamically_consistent_frame(J, M, rcond, "echelon").W[..., -2:, 0]
        if np.any(flips < 0):
            return "sobol", None
    edge = singular_edge(robot, region)
    return ("duffy" if edge else "gauss"), edge


def _refinements(rule: str, n: int, points: int | None, max_points: int, copies: int = 1):
    """Rule sizes, coarse to fine: nodes per axis (Gauss, Duffy) or total points (Sobol). Given
    ``points``: the smallest rule of at least that many nodes and a coarser one (for the error
    estimate); else a growing sequence up to ``max_points`` nodes. ``copies``: the Duffy rule's
    d pyramids (d k^n nodes)."""
    if rule in ("gauss", "duffy"):
        if points is not None:
            k = max(1, round(math.exp((math.log(points) - math.log(copies)) / n)))
            while copies * k**n < points:  # exactly: the least k with d k^n >= points
                k += 1
            while k > 1 and copies * (k - 1) ** n >= points:
                k -= 1
            yield from (max(1, k - 2), k)
            return
        k = 3
        while copies * k**n <= max_points:
            yield k
            k = max(k + 1, int(np.ceil(k * 1.2)))  # small steps: the rules converge fast
    else:
        if points is not None:
            yield from (max(1, points // 2), points)
            return
        N = 256
        while N <= max_points:
            yield N
            N *= 2


def _least(ok, lo: int, hi: int) -> int | None:
    """The smallest r in [lo, hi] with ``ok(r)`` (``ok`` monotone: False, ..., False, True, ...),
    or None."""
    if lo > hi or not ok(hi):
        return None
    while lo < hi:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if ok(mid) else (mid + 1, hi)
    return lo


def _plan(rule: str, robot: Manipulator, basis: Basis, points: int | None, max_points: int,
          copies: int, invariant: bool, max_work: float) -> list[tuple[int, int, float]]:
    """The rules of a fit, coarse to fine, as (size, nodes, :func:`rule_work`), checked before
    any of them runs: each can determine the p coefficients (at least p nodes, and for a tensor
    rule :func:`bases.axis_nodes` per axis), has at most :func:`point_limit` nodes, and the fit's
    first two rules (all of them, given ``points``) cost at most ``max_work``. ValueError
    otherwise, with the number of points to ask for."""
    n, s, p = robot.n, robot.s, basis.p
    limit = point_limit(p, n)
    axis = axis_nodes(basis) if rule in ("gauss", "duffy") else 1

    def enough_for(size, N):  # a rule that can determine c
        return N >= p and size >= axis

    def rules(request):
        return [(k, N, rule_work(p, n, s, N, invariant))
                for k in _refinements(rule, n, request, max_points, copies)
                for N in [quadrature.node_count(rule, k, n, copies)]]

    what = f"{p} basis functions in {n} joints"
    # the smallest request whose coarser rule (the error estimate's) can determine c
    enough = max(4 * p, copies * (3 + max(axis, int(p ** (1 / n)))) ** n)  # k - 2 > p^(1/n)
    least = _least(lambda r: enough_for(*rules(r)[0][:2]), 1, enough)
    assert least is not None
    least_nodes = rules(least)[-1][1]
    if least_nodes > limit:
        raise ValueError(
            f"the basis is too large for the memory: the least {rule} rule that can determine "
            f"the coefficients of {what}, with a coarser one to compare against, has "
            f"{least_nodes} nodes, more than the {limit} that fit in "
            f"{memory_budget() >> 20} MiB; lower the degree")
    if points is None:
        plan = [r for r in rules(None) if enough_for(*r[:2])]
        if len(plan) < 2:
            raise ValueError(
                f"too few quadrature points for the basis: the refinement up to max_points = "
                f"{max_points} has {len(plan)} {rule} rule(s) that can determine the {p} "
                f"coefficients of {what}, and needs two; raise max_points, or ask for at least "
                f"{least} points")
        fixed = plan[:2]
    else:
        if points > limit:  # (before rules(points): a huge request has no float work)
            raise ValueError(
                f"points = {points} is more than the {limit} quadrature points that fit in "
                f"{memory_budget() >> 20} MiB for {what} (~{bytes_per_node(p, n)} bytes per "
                f"point); ask for fewer points")
        plan = fixed = rules(points)
        if not enough_for(*plan[0][:2]):
            per_axis = f" and {axis} per axis" if axis > 1 else ""
            raise ValueError(
                f"too few quadrature points for the basis: points = {points} gives a {rule} "
                f"rule of {plan[-1][1]} nodes whose error is estimated against a coarser rule "
                f"of {plan[0][1]}, and each needs at least the {p} nodes{per_axis} that {what} "
                f"need; ask for at least {least} points (a rule of {least_nodes} nodes)")
        if plan[-1][1] > limit:
            raise ValueError(
                f"points = {points} gives a {rule} rule of {plan[-1][1]} nodes, more than the "
                f"{limit} that fit in {memory_budget() >> 20} MiB for {what} "
                f"(~{bytes_per_node(p, n)} bytes per node); ask for fewer points")
    work = sum(w for *_, w in fixed)
    if work > max_work:
        top = limit if points is None else points  # the most points worth asking for
        over = _least(lambda r: sum(w for *_, w in rules(r)) > max_work, least, top)
        most = top if over is None else over - 1
        lower = "lower the degree" if most < least else \
            f"ask for at most {most} points, or lower the degree"
        steps = f", up to {MAX_ALIGN} frame alignments each" if invariant else ""
        raise ValueError(
            f"the fit would cost ~{work:.1e} multiply-adds ({what}, {rule} rules of "
            f"{' + '.join(str(N) for _, N, _ in fixed)} nodes{steps}; see ritz.rule_work), "
            f"more than the bound of {max_work:.0e} (about a minute on one core); {lower}")
    return plan


def fit(
    robot: Manipulator,
    basis: Basis | str = "linear",
    region: Box | None = None,
    *,
    degree: int = 2,
    points: int | None = None,
    rule: str = "auto",
    tol: float | None = None,
    max_points: int = 200_000,
    rcond: float = RCOND,
    seed: int = 0,
    orientation: str | None = None,
    weight="inertia",
    progress: bool = False,
    max_work: float = MAX_WORK,
) -> FitReport:
    """Fit h(q) = c^T phi(q) minimising the approximation error (14) over ``region``.

    ``basis`` is a basis object or a name (``linear``, ``polynomial`` and ``fourier``, the last two
    of ``degree``); ``region`` defaults to the paper's (0, pi/2)^n. With ``points`` the rule is
    the smallest of at least that many nodes (Gauss: k^n, Duffy: d k^n, Sobol: a power of 2;
    ``FitReport.points`` says how many) and the quadrature error is estimated against a coarser
    rule (k - 2 per axis, or half the Sobol points); a ``points`` for which that coarser rule has
    fewer nodes than the basis has functions is refused, with the least that works. Without,
    the rule is refined until the coefficients change by less than ``tol`` (default
    :data:`DEFAULT_TOL` of the rule: 1e-6 for Gauss and Duffy, 1e-5 for Sobol); if
    ``max_points`` comes first, a RuntimeWarning says so and ``converged`` is False.

    ``max_work`` bounds the multiply-adds (:func:`rule_work`, default :data:`MAX_WORK`, about
    a minute): a fit whose rules (the first two of a refinement) would cost more is refused
    before any work, saying what to lower; a refinement stops (and warns) before a rule that
    would take it past the bound.

    ``rule`` is ``"gauss"``, ``"sobol"``, ``"duffy"`` (Gauss with a Duffy transform towards
    the edge where J is singular, found automatically) or ``"auto"`` (see ``_auto_rule``).
    ``orientation`` is the sign convention of W in eq. (14) (see ``null_space_basis``); the
    default is the paper's ``"echelon"`` for s = 1 (it reproduces eq. (24)) and
    ``"invariant"`` for s > 1: the functional minimised over the frame W -> W R(q) as well
    (see ``_invariant``), which makes it independent of the choice of W; every pointwise choice
    of W jumps somewhere for even s (``null_space_basis``), and (14) with a jumping W is not the
    approximation problem one means.

    ``weight`` is G(q) of the inverse to approximate: ``"inertia"`` (M, the DC inverse, the
    paper's), ``"identity"`` (the pseudo-inverse) or a callable G(q) -> (N, n, n); one code
    path (``functional.integrands``). ``region`` defaults to the robot's ``joint_limits`` if it
    has them, else the paper's (0, pi/2)^n. ``progress``: a tqdm bar on stderr over the
    multiply-adds of the fit, advanced in every alignment step (with the rule's points and the
    last change; ``ikgym fit`` shows it on a terminal).

    The paper's 3R, linear basis, (0, pi/2)^3: eq. (22) to the printed digits,

    >>> from ikgym.robots import planar3r
    >>> report = fit(planar3r())
    >>> report.rule, report.converged, bool(report.quadrature_error < 1e-6)
    ('duffy', True, True)
    >>> print(np.round(report.coefficients[:, 0], 3))
    [ 0.485 -0.064  0.107]
    >>> print(f"E(c*)/D = {report.relative_error:.3f}")
    E(c*)/D = 0.287
    """
    t0 = time.perf_counter()
    if isinstance(basis, str):
        basis = make_basis(basis, robot.n, degree)
    if basis.n != robot.n:
        raise ValueError(f"basis is for n = {basis.n} joints but the robot has n = {robot.n}")
    if robot.s < 1:
        raise ValueError(f"the extended Jacobian needs a redundant arm (s = n - m >= 1); "
                         f"{robot!r} has n = {robot.n} joints and m = {robot.m} task "
                         f"coordinates; use a smaller task (e.g. task='position') or more joints")
    if orientation is None:
        orientation = "echelon" if robot.s == 1 else "invariant"
    if orientation not in FIT_ORIENTATIONS:
        raise ValueError(f"unknown orientation {shown(orientation)}; choose one of "
                         f"{', '.join(FIT_ORIENTATIONS)}")
    if orientation == "echelon" and robot.s != 1:  # as null_space_basis, before any work
        raise ValueError(f"orientation='echelon' is defined for s = 1, got s = {robot.s}; use "
                         f"'invariant' (the default for s > 1) or 'continuous'")
    points = None if points is None else _count(points, "points")
    max_points = _count(max_points, "max_points")
    for label, value in (("tol", tol), ("max_work", max_work)):
        if value is not None and finite_number(value, label, "positive and finite") <= 0:
            raise ValueError(f"{label} must be positive and finite, got {shown(value)}")
    rcond_range = ("in (0, 1): the sigma_min / sigma_max of J below which a node counts as "
                   "near-singular and is dropped")
    if not 0 < finite_number(rcond, "rcond", rcond_range) < 1:
        raise ValueError(f"rcond must be {rcond_range}; got {shown(rcond)}")
    if region is not None and not isinstance(region, Box):
        raise TypeError(f"region must be a Box (Box(lo, hi), or Box.parse('0:pi/2,...')), got "
                        f"{type(region).__name__}")
    region = default_region(robot) if region is None else region
    if region.n != robot.n:
        raise ValueError(f"region has {region.n} joints but the robot has n = {robot.n}")
    within_limits(robot, region)
    edge = None
    if rule == "auto":
        rule, edge = _auto_rule(robot, region, rcond, orientation)
    if rule not in quadrature.RULES:
        raise ValueError(f"unknown quadrature rule {shown(rule)}; choose one of "
                         f"{', '.join(quadrature.RULES)} or auto")
    if rule == "duffy" and edge is None:
        edge = singular_edge(robot, region)
    if rule == "duffy" and edge is None:
        raise ValueError("rule='duffy' needs an edge of the region along which J is singular; "
                         "there is none here: use rule='gauss'")
    max_points = min(max_points, point_limit(basis.p, robot.n))  # refinement stops there
    tol = DEFAULT_TOL[rule] if tol is None else tol
    copies = len(edge[0]) if edge is not None else 1
    plan = _plan(rule, robot, basis, points, max_points, copies, orientation == "invariant",
                 max_work)

    from tqdm.auto import tqdm

    previous, change, result, spent = None, np.inf, None, 0.0
    bar = tqdm(total=min(sum(w for *_, w in plan), max_work), desc="Ritz fit", unit="op",
               unit_scale=True, file=sys.stderr, disable=not progress, leave=False)

    def advance(work: float) -> None:
        nonlocal spent
        spent += work
        bar.update(work)

    stop, knob = f"max_points = {max_points}", "max_points"
    for size, count, work in plan:
        if points is None and previous is not None and spent + work > max_work:
            stop, knob = f"max_work = {max_work:.0e} before {count} points", "max_work"
            break  # and warns
        if edge is not None:  # the Duffy rule (edge is set exactly when rule == "duffy")
            nodes, weights = quadrature.duffy(region, size, *edge)
        elif rule == "gauss":
            nodes, weights = quadrature.gauss_legendre(region, size)
        else:
            nodes, weights = quadrature.sobol(region, size, seed)
        bar.set_postfix_str(f"{len(nodes)} points" + (
            f", change {change:.1e} (tol {tol:.0e})" if np.isfinite(change) else ""))
        result = (*_solve(basis, robot, nodes, weights, rcond, orientation, weight, previous,
                          advance), len(nodes))
        if previous is not None:
            change = float(np.max(np.abs(result[0] - previous)))
            if points is None and change < tol:
                break
        previous = result[0]
    bar.close()
    assert result is not None  # _plan gives at least two rules
    c, error, trace_d, dropped, cond, n_nodes = result
    converged = points is not None or change < tol
    if not converged:
        warnings.warn(
            f"Ritz fit not converged: the coefficients still changed by {change:.1e} > tol = "
            f"{tol:.1e} at {n_nodes} points (stopped by {stop}); raise tol or {knob}, or fix "
            f"the number of points", RuntimeWarning, stacklevel=2)
    meta = {"robot": repr(robot), "region": region.to_dict(), "orientation": orientation,
            "weight": weight if isinstance(weight, str) else getattr(weight, "__name__", "G")}
    if edge is not None:
        meta["duffy_edge"] = {"axes": list(edge[0]), "upper": list(edge[1])}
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
