"""The approximation error functional (14) and its Ritz form (21)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..inverses import RCOND, dynamically_consistent_frame, regular_mask
from ..inverses import transpose as _T
from ..robots import Manipulator


@dataclass(frozen=True)
class Integrands:
    """Pointwise ingredients of eq. (14) at the regular quadrature nodes."""

    P: np.ndarray  #: P^DC = J^DC# J^DC#^T + W W^T, (N, n, n)
    W: np.ndarray  #: W = M^-1 K, (N, n, s)
    m: np.ndarray  #: volume form m(q) = det(J M^-1 J^T), (N,)
    regular: np.ndarray  #: mask over all nodes; the rest were near-singular and dropped


def integrands(robot: Manipulator, nodes: np.ndarray, rcond: float = RCOND,
               orientation: str = "echelon") -> Integrands:
    """P^DC(q), W(q) and m(q) at ``nodes``, dropping those where J is near-singular.

    ``orientation`` picks the sign of W (s = 1; see ``null_space_basis``): ``"echelon"``, the
    paper's, reproduces eq. (24); ``"continuous"`` orients W continuously over the region.

    m(q) vanishes where J loses rank, so near-singular nodes carry (almost) no weight in (14);
    they are dropped rather than inverted, and counted.
    """
    J = robot.jacobian(nodes)
    regular = regular_mask(J, rcond)
    J, M = J[regular], robot.inertia(nodes[regular])
    J_dc, W, m_q = dynamically_consistent_frame(J, M, rcond, orientation, with_volume=True)
    P = J_dc @ _T(J_dc) + W @ _T(W)
    return Integrands(P=P, W=W, m=m_q, regular=regular)


def ritz_matrices(basis, ing: Integrands, nodes: np.ndarray, weights: np.ndarray):
    """Q, R, D of eq. (21) by quadrature:

    .. math::
        Q = \\int D\\phi\\, P^{DC} D\\phi^T m\\, dq, \\quad
        R = \\int D\\phi\\, W\\, m\\, dq, \\quad D = \\int m\\, I_s\\, dq,

    with D phi = d phi / dq of shape (p, n). Returns Q (p, p), R (p, s), D (s, s).
    """
    Dphi = basis.jacobian(nodes[ing.regular])  # (N, p, n)
    wm = weights[ing.regular] * ing.m
    # sums over the nodes k and joints i as single matrix products (BLAS), not einsum loops
    Q = np.tensordot(wm[:, None, None] * (Dphi @ ing.P), Dphi, axes=([0, 2], [0, 2]))
    R = np.tensordot(wm[:, None, None] * Dphi, ing.W, axes=([0, 2], [0, 1]))
    s = ing.W.shape[-1]
    return 0.5 * (Q + Q.T), R, wm.sum() * np.eye(s)


def approximation_error(c: np.ndarray, Q: np.ndarray, R: np.ndarray, D: np.ndarray) -> float:
    """E(c) = tr(c^T Q c - 2 c^T R + D), eq. (21) (the trace covers s >= 2)."""
    return float(np.trace(c.T @ Q @ c) - 2 * np.trace(c.T @ R) + np.trace(D))
