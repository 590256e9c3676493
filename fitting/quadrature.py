"""Quadrature rules on a box: tensor Gauss-Legendre and scrambled Sobol (scipy.stats.qmc)."""

from __future__ import annotations

import numpy as np
from scipy.stats import qmc

from .regions import Box

RULES = ("gauss", "sobol", "duffy")


def gauss_legendre(box: Box, per_axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Tensor-product Gauss-Legendre rule with ``per_axis`` nodes per joint: (nodes, weights)."""
    if per_axis < 1:
        raise ValueError(f"per_axis must be >= 1, got {per_axis}")
    x, w = np.polynomial.legendre.leggauss(per_axis)
    lo, hi = np.asarray(box.lo), np.asarray(box.hi)
    half = (hi - lo) / 2
    axes = [lo[i] + half[i] * (x + 1) for i in range(box.n)]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, box.n)
    weights = np.prod(np.stack(np.meshgrid(*([w] * box.n), indexing="ij"), -1), -1).ravel()
    return nodes, weights * np.prod(half)


def duffy(box: Box, per_axis: int, axes: tuple[int, int],
          corner: tuple[bool, bool] = (False, False)) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre with a Duffy transform of the (a, b) face towards one of its corners.

    For an integrand that is bounded but not smooth along the edge where q_a and q_b reach
    that corner (the 3R's singular edge q2 = q3 = 0 on (0, pi/2)^3), the square is split along
    its diagonal and each triangle mapped to the unit square by (s, t) -> (s, s t): functions of
    the distance to the edge and of the direction become smooth in (s, t), and the rule
    converges spectrally again. ``corner[i]`` picks the upper bound of axes[i] instead of the
    lower. Nodes: 2 per_axis^n.
    """
    if per_axis < 1:
        raise ValueError(f"per_axis must be >= 1, got {per_axis}")
    a, b = axes
    if a == b or not (0 <= a < box.n and 0 <= b < box.n):
        raise ValueError(f"duffy axes must be two different joints of the box, got {axes!r}")
    x, w = np.polynomial.legendre.leggauss(per_axis)
    u, wu = (x + 1) / 2, w / 2
    s_, t_ = (g.ravel() for g in np.meshgrid(u, u, indexing="ij"))
    w_st = np.outer(wu, wu).ravel() * s_  # Jacobian of (s, t) -> (s, s t) is s
    lo, hi = np.asarray(box.lo), np.asarray(box.hi)

    def along(i, frac, upper):  # distance frac of the way from the chosen corner
        return hi[i] - (hi[i] - lo[i]) * frac if upper else lo[i] + (hi[i] - lo[i]) * frac

    pair = np.concatenate([np.stack([along(a, s_, corner[0]), along(b, s_ * t_, corner[1])], -1),
                           np.stack([along(a, s_ * t_, corner[0]), along(b, s_, corner[1])], -1)])
    w_pair = np.concatenate([w_st, w_st]) * (hi[a] - lo[a]) * (hi[b] - lo[b])
    rest = [i for i in range(box.n) if i not in axes]
    if rest:
        sub = Box(tuple(lo[rest]), tuple(hi[rest]))
        r_nodes, r_weights = gauss_legendre(sub, per_axis)
    else:
        r_nodes, r_weights = np.zeros((1, 0)), np.ones(1)
    nodes = np.empty((len(r_nodes), len(pair), box.n))
    nodes[..., rest] = r_nodes[:, None, :]
    nodes[..., list(axes)] = pair[None]
    return nodes.reshape(-1, box.n), np.outer(r_weights, w_pair).ravel()


def sobol(box: Box, points: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Scrambled Sobol points (a power of two, rounded up) with equal weights volume / N."""
    if points < 1:
        raise ValueError(f"points must be >= 1, got {points}")
    m = int(np.ceil(np.log2(points)))
    unit = qmc.Sobol(d=box.n, scramble=True, seed=seed).random_base2(m)
    nodes = qmc.scale(unit, box.lo, box.hi)
    return nodes, np.full(len(nodes), box.volume / len(nodes))

