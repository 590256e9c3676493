"""The approximation error functional (14) and its Ritz form (21)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..inverses import RCOND, aligned_to, dynamically_consistent_frame, regular_mask
from ..inverses import transpose as _T
from ..robots import Manipulator

#: the weights G(q) of the inverse that the extended Jacobian approximates (or a callable G(q))
WEIGHTS = ("inertia", "identity")


@dataclass(frozen=True)
class Integrands:
    """Pointwise ingredients of eq. (14) at the regular quadrature nodes."""

    P: np.ndarray  #: P^DC = J^DC# J^DC#^T + W W^T, (N, n, n)
    W: np.ndarray  #: W = M^-1 K, (N, n, s)
    m: np.ndarray  #: volume form m(q) = det(J M^-1 J^T), (N,)
    regular: np.ndarray  #: mask over all nodes; the rest were near-singular and dropped


def weight_matrices(robot: Manipulator, nodes: np.ndarray, weight) -> np.ndarray:
    """G(q) at ``nodes``: M(q) (``"inertia"``: the DC inverse), I (``"identity"``: the
    pseudo-inverse) or ``weight(nodes)`` for a callable returning (N, n, n)."""
    if callable(weight):
        G = np.asarray(weight(nodes), dtype=float)
        if G.shape != nodes.shape[:-1] + (robot.n, robot.n):
            raise ValueError(f"weight(q) must return shape (N, {robot.n}, {robot.n}) for N "
                             f"configurations, got {G.shape}")
        return G
    if weight == "inertia":
        return robot.inertia(nodes)
    if weight == "identity":
        return np.broadcast_to(np.eye(robot.n), nodes.shape[:-1] + (robot.n, robot.n))
    raise ValueError(f"unknown weight {weight!r}; choose one of {', '.join(WEIGHTS)} or pass a "
                     f"callable G(q) returning symmetric positive definite (N, n, n) matrices")


def integrands(robot: Manipulator, nodes: np.ndarray, rcond: float = RCOND,
               orientation: str = "echelon", weight="inertia") -> Integrands:
    """P(q), W(q) and m(q) at ``nodes``, dropping those where J is near-singular.

    ``weight`` is G(q) of the weighted inverse J^G# = G^-1 J^T (J G^-1 J^T)^-1 that is
    approximated: ``"inertia"`` (M, the DC inverse, the paper's), ``"identity"`` (the
    pseudo-inverse: the EJ approximating it, as Tchon et al.) or a callable G(q); in eq. (14)
    M stands for G throughout (W^T G W = I_s, m = det(J G^-1 J^T)).

    ``orientation`` picks the sign of W (s = 1; see ``null_space_basis``): ``"echelon"``, the
    paper's, reproduces eq. (24); ``"continuous"`` orients W continuously over the region;
    ``"invariant"`` starts from ``"continuous"`` and is realigned by the fit (:func:`align`).

    m(q) vanishes where J loses rank, so near-singular nodes carry (almost) no weight in (14);
    they are dropped rather than inverted, and counted.
    """
    if weight == "inertia":  # J and M in one model pass
        _, J, M, *_ = robot.terms(nodes)
        regular = regular_mask(J, rcond)
        J, G = J[regular], M[regular]
    else:
        J = robot.jacobian(nodes)
        regular = regular_mask(J, rcond)
        J, G = J[regular], weight_matrices(robot, nodes[regular], weight)
    frame = dynamically_consistent_frame(
        J, G, rcond, "continuous" if orientation == "invariant" else orientation,
        with_volume=True)
    assert frame.J_dc is not None and frame.volume is not None  # both asked for
    P = frame.J_dc @ _T(frame.J_dc) + frame.W @ _T(frame.W)
    return Integrands(P=P, W=frame.W, m=frame.volume, regular=regular)


def align(basis, ing: Integrands, nodes: np.ndarray, c: np.ndarray, Dphi=None) -> Integrands:
    """The integrands with W replaced by the basis aligned to Dh = c^T D phi at every node
    (``inverses.aligned_to``): the minimiser over W -> W R(q), R(q) orthogonal, of (14).
    ``Dphi``: D phi at the regular nodes, if already known."""
    Dphi = basis.jacobian(nodes[ing.regular]) if Dphi is None else Dphi
    Dh = c.T @ Dphi  # (N, s, n)
    return replace(ing, W=aligned_to(ing.W, Dh))


def ritz_matrices(basis, ing: Integrands, nodes: np.ndarray, weights: np.ndarray, Dphi=None):
    """Q, R, D of eq. (21) by quadrature:

    .. math::
        Q = \\int D\\phi\\, P^{DC} D\\phi^T m\\, dq, \\quad
        R = \\int D\\phi\\, W\\, m\\, dq, \\quad D = \\int m\\, I_s\\, dq,

    with D phi = d phi / dq of shape (p, n). Returns Q (p, p), R (p, s), D (s, s). Q and D
    depend on W only through W W^T (P^DC = E_2 E_2^T), so only R depends on the choice of W.
    ``Dphi``: D phi at the regular nodes, if already known.
    """
    Dphi = basis.jacobian(nodes[ing.regular]) if Dphi is None else Dphi  # (N, p, n)
    wm = weights[ing.regular] * ing.m
    # sums over the nodes k and joints i as single matrix products (BLAS), not einsum loops
    Q = np.tensordot(wm[:, None, None] * (Dphi @ ing.P), Dphi, axes=([0, 2], [0, 2]))
    s = ing.W.shape[-1]
    return 0.5 * (Q + Q.T), ritz_rhs(basis, ing, nodes, weights, Dphi), wm.sum() * np.eye(s)


def ritz_rhs(basis, ing: Integrands, nodes: np.ndarray, weights: np.ndarray,
             Dphi=None) -> np.ndarray:
    """R of eq. (21) alone, (p, s): the one term of (21) that depends on the choice of W."""
    return rhs_operator(basis, ing, nodes, weights, Dphi)(ing.W)


def rhs_operator(basis, ing: Integrands, nodes: np.ndarray, weights: np.ndarray, Dphi=None):
    """W -> R = int D phi W m dq of eq. (21), with D phi m laid out once as a (p, N n) matrix
    (for the fit's many frames W of one rule: each R is then one matrix product)."""
    wm = weights[ing.regular] * ing.m
    Dphi = basis.jacobian(nodes[ing.regular]) if Dphi is None else Dphi
    A = np.ascontiguousarray(np.swapaxes(wm[:, None, None] * Dphi, 0, 1)).reshape(
        Dphi.shape[1], -1)

    def R(W: np.ndarray) -> np.ndarray:
        return A @ W.reshape(-1, W.shape[-1])

    return R


def approximation_error(c: np.ndarray, Q: np.ndarray, R: np.ndarray, D: np.ndarray) -> float:
    """E(c) = tr(c^T Q c - 2 c^T R + D), eq. (21) (the trace covers s >= 2)."""
    return float(np.trace(c.T @ Q @ c) - 2 * np.trace(c.T @ R) + np.trace(D))
