"""Quadrature rules on a box: tensor Gauss-Legendre and scrambled Sobol (scipy.stats.qmc)."""

from __future__ import annotations

import numpy as np
from scipy.stats import qmc

from .regions import Box

RULES = ("gauss", "sobol")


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


def sobol(box: Box, points: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Scrambled Sobol points (a power of two, rounded up) with equal weights volume / N."""
    if points < 1:
        raise ValueError(f"points must be >= 1, got {points}")
    m = int(np.ceil(np.log2(points)))
    unit = qmc.Sobol(d=box.n, scramble=True, seed=seed).random_base2(m)
    nodes = qmc.scale(unit, box.lo, box.hi)
    return nodes, np.full(len(nodes), box.volume / len(nodes))


def rule(box: Box, kind: str, points: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A rule with about ``points`` nodes: Gauss with ceil(points^(1/n)) per axis, or Sobol."""
    if kind == "gauss":
        return gauss_legendre(box, max(1, int(np.ceil(points ** (1 / box.n) - 1e-9))))
    if kind == "sobol":
        return sobol(box, points, seed)
    raise ValueError(f"unknown quadrature rule {kind!r}; choose one of {', '.join(RULES)}")
