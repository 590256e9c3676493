"""Compiled (numba) kernels of the inverses for one small matrix at a time, for inner loops.

The same formulas as :mod:`ikgym.inverses.pseudo` and :mod:`ikgym.inverses.extended`, by
Gaussian elimination with partial pivoting on k <= 7 matrices, with no checks beyond a flag: each
returns False where a pivot vanishes or the result blows up (|entry| >= ``BLOW_UP``), and the
caller then takes the validated path, which either gives the value or says why the configuration
is singular. The tests check these kernels against the numpy ones.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: a result entry this large counts as blown up (the validated path decides)
BLOW_UP = 1e6


@njit(cache=True)
def solve(A, B, X):
    """X = A^-1 B for A (k, k), B (k, r) (A and B left untouched); False if a pivot is 0."""
    k, r = A.shape[0], B.shape[1]
    a = A.copy()
    X[:, :] = B
    for c in range(k):
        p = c
        for i in range(c + 1, k):
            if abs(a[i, c]) > abs(a[p, c]):
                p = i
        if a[p, c] == 0.0:
            return False
        if p != c:
            for j in range(k):
                a[c, j], a[p, j] = a[p, j], a[c, j]
            for j in range(r):
                X[c, j], X[p, j] = X[p, j], X[c, j]
        for i in range(c + 1, k):
            f = a[i, c] / a[c, c]
            if f != 0.0:
                for j in range(c + 1, k):
                    a[i, j] -= f * a[c, j]
                for j in range(r):
                    X[i, j] -= f * X[c, j]
    for c in range(k - 1, -1, -1):
        for j in range(r):
            s = X[c, j]
            for i in range(c + 1, k):
                s -= a[c, i] * X[i, j]
            X[c, j] = s / a[c, c]
    return True


@njit(cache=True)
def _finite_below(X, bound):
    for v in X.flat:
        if not abs(v) < bound:  # also NaN
            return False
    return True


@njit(cache=True)
def pseudo_inverse(J, out):
    """out = J^T (J J^T)^-1, shape (n, m)."""
    Xt = np.empty((J.shape[0], J.shape[1]))
    if not solve(J @ J.T, J, Xt):
        return False
    out[:, :] = Xt.T
    return _finite_below(out, BLOW_UP)


@njit(cache=True)
def dynamically_consistent_inverse(J, M, out):
    """out = M^-1 J^T (J M^-1 J^T)^-1, shape (n, m)."""
    m, n = J.shape
    MinvJt = np.empty((n, m))
    if not solve(M, np.ascontiguousarray(J.T), MinvJt):
        return False
    Xt = np.empty((m, n))
    if not solve(J @ MinvJt, np.ascontiguousarray(MinvJt.T), Xt):
        return False
    out[:, :] = Xt.T
    return _finite_below(out, BLOW_UP)


@njit(cache=True)
def damped_least_squares(J, damping, out):
    """out = J^T (J J^T + damping^2 I)^-1 (defined everywhere)."""
    m = J.shape[0]
    G = J @ J.T
    for i in range(m):
        G[i, i] += damping * damping
    Xt = np.empty((m, J.shape[1]))
    if not solve(G, J, Xt):
        return False
    out[:, :] = Xt.T
    return True


@njit(cache=True)
def extended_jacobian_inverse(J, Dh, out):
    """out = the m first columns of [J; Dh]^-1, shape (n, m)."""
    m, n = J.shape
    Jbar = np.empty((n, n))
    Jbar[:m], Jbar[m:] = J, Dh
    E = np.zeros((n, m))
    for i in range(m):
        E[i, i] = 1.0
    if not solve(Jbar, E, out):
        return False
    return _finite_below(out, BLOW_UP)


@njit(cache=True)
def extended_velocity(J, Dh, v, out):
    """out = q' with [J; Dh] q' = [v; 0]; False where |q'|^2 >= 1e12 or a pivot vanishes."""
    m, n = J.shape
    Jbar = np.empty((n, n))
    Jbar[:m], Jbar[m:] = J, Dh
    rhs = np.zeros((n, 1))
    rhs[:m, 0] = v
    X = np.empty((n, 1))
    if not solve(Jbar, rhs, X):
        return False
    out[:] = X[:, 0]
    return np.sum(out * out) < 1e12


@njit(cache=True)
def leakage(J, M, Jinv):
    """delta = |J M^-1 (I - J^T J#^T)|_F^2."""
    m, n = J.shape
    MinvJt = np.empty((n, m))
    if not solve(M, np.ascontiguousarray(J.T), MinvJt):
        return np.inf
    JMinv = MinvJt.T
    R = JMinv - (JMinv @ J.T) @ Jinv.T
    return np.sum(R * R)
