"""Quadrature rules on a box: tensor Gauss-Legendre and scrambled Sobol (scipy.stats.qmc)."""

from __future__ import annotations

import numpy as np

from .regions import Box

RULES = ("gauss", "sobol", "duffy")


def node_count(rule: str, size: int, n: int, copies: int = 1) -> int:
    """Nodes of ``rule`` at ``size`` in ``n`` joints: per_axis^n (Gauss), d per_axis^n (Duffy,
    ``copies`` = d pyramids), the power of two at or above ``size`` (Sobol)."""
    if rule == "sobol":
        return 1 << (int(size) - 1).bit_length()
    return (copies if rule == "duffy" else 1) * int(size) ** n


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


def duffy(box: Box, per_axis: int, axes: tuple[int, ...],
          corner: tuple[bool, ...] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre with a Duffy transform of the face of ``axes`` towards one of its corners.

    For an integrand that is bounded but not smooth where the d = len(axes) joints all reach
    that corner (the 3R's singular edge q2 = q3 = 0 on (0, pi/2)^3, d = 2; the planar 4R's
    q2 = q3 = q4 = 0, d = 3), the d-cube is split into d pyramids by which coordinate is the
    largest, and each is mapped to the unit cube by x_i = s, x_j = s t_j (j != i), Jacobian
    s^(d-1): functions of the distance to the corner and of the direction become smooth in
    (s, t), and the rule converges spectrally again. ``corner[i]`` picks the upper bound of
    axes[i] instead of the lower (default: all lower). Nodes: d per_axis^n.
    """
    if per_axis < 1:
        raise ValueError(f"per_axis must be >= 1, got {per_axis}")
    axes = tuple(int(a) for a in axes)
    d = len(axes)
    if d < 2 or len(set(axes)) != d or not all(0 <= a < box.n for a in axes):
        raise ValueError(f"duffy axes must be at least two different joints of the box, got "
                         f"{axes!r}")
    corner = (False,) * d if corner is None else tuple(bool(c) for c in corner)
    if len(corner) != d:
        raise ValueError(f"corner must give one flag per axis ({d}), got {corner!r}")
    x, w = np.polynomial.legendre.leggauss(per_axis)
    u, wu = (x + 1) / 2, w / 2
    grid = np.stack([g.ravel() for g in np.meshgrid(*[u] * d, indexing="ij")], -1)  # (s, t...)
    w_grid = np.prod(np.stack([g.ravel() for g in np.meshgrid(*[wu] * d, indexing="ij")], -1),
                     -1) * grid[:, 0] ** (d - 1)  # Jacobian of the pyramid map: s^(d-1)
    lo, hi = np.asarray(box.lo), np.asarray(box.hi)
    pyramids = np.empty((d, len(grid), d))  # pyramid i: coordinate i is s, the others s t_j
    for i in range(d):
        others = [j for j in range(d) if j != i]
        pyramids[i][:, i] = grid[:, 0]
        pyramids[i][:, others] = grid[:, :1] * grid[:, 1:]
    frac = pyramids.reshape(-1, d)
    lo_a, hi_a, up = lo[list(axes)], hi[list(axes)], np.array(corner)
    face = np.where(up, hi_a - (hi_a - lo_a) * frac, lo_a + (hi_a - lo_a) * frac)
    w_face = np.tile(w_grid, d) * np.prod(hi_a - lo_a)
    rest = [i for i in range(box.n) if i not in axes]
    if rest:
        sub = Box(tuple(lo[rest]), tuple(hi[rest]))
        r_nodes, r_weights = gauss_legendre(sub, per_axis)
    else:
        r_nodes, r_weights = np.zeros((1, 0)), np.ones(1)
    nodes = np.empty((len(r_nodes), len(face), box.n))
    nodes[..., rest] = r_nodes[:, None, :]
    nodes[..., list(axes)] = face[None]
    return nodes.reshape(-1, box.n), np.outer(r_weights, w_face).ravel()


def sobol(box: Box, points: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Scrambled Sobol points (a power of two, rounded up) with equal weights volume / N."""
    if points < 1:
        raise ValueError(f"points must be >= 1, got {points}")
    m = (int(points) - 1).bit_length()  # 2^m = node_count("sobol", points, n)
    from scipy.stats import qmc  # here: scipy.stats costs 0.8 s to import, and only Sobol needs it

    unit = qmc.Sobol(d=box.n, scramble=True, seed=seed).random_base2(m)
    nodes = qmc.scale(unit, box.lo, box.hi)
    return nodes, np.full(len(nodes), box.volume / len(nodes))

