"""Compiled (numba) kernels of the inverses for one small matrix at a time, for inner loops.

The same formulas as :mod:`ikgym.inverses.pseudo` and :mod:`ikgym.inverses.extended`, by
Gaussian elimination with partial pivoting on small matrices, allocation-free (``W`` is a work
array of shape (WORK, K, K), K >= n), with no checks beyond a flag: each returns False where a
pivot vanishes or the result blows up (|entry| >= ``BLOW_UP``); the caller then takes the
validated path, which gives the value or says why the configuration is singular. The tests check
these kernels against the numpy ones.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: a result entry this large counts as blown up (the validated path decides)
BLOW_UP = 1e6
#: work matrices the kernels need
WORK = 6
#: njit for these allocation-free kernels: no reference counting of the arrays they view (as
#: ``ikgym.robots.inner.kernel``, which this layer may not import)
kernel = njit(error_model="numpy", _nrt=False)  # type: ignore[call-overload]  # private option


def work(n: int) -> np.ndarray:
    """A work array for matrices up to n x n."""
    return np.empty((WORK, n, n))


@kernel
def solve(A, B, X, a):
    """X = A^-1 B for A (k, k), B (k, r), using ``a`` (>= k x k) as scratch; False if a
    pivot is 0. X may not alias B's rows... it may be B itself."""
    k, r = A.shape[0], B.shape[1]
    for i in range(k):
        for j in range(k):
            a[i, j] = A[i, j]
        for j in range(r):
            X[i, j] = B[i, j]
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


@kernel
def _gram(A, B, G):
    """G = A B^T."""
    for i in range(A.shape[0]):
        for j in range(B.shape[0]):
            s = 0.0
            for k in range(A.shape[1]):
                s += A[i, k] * B[j, k]
            G[i, j] = s


@kernel
def _transpose_into(X, out):
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            out[j, i] = X[i, j]


@kernel
def _bounded(X):
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            if not abs(X[i, j]) < BLOW_UP:  # also NaN
                return False
    return True


@kernel
def pseudo_inverse(J, out, W):
    """out = J^T (J J^T)^-1, shape (n, m)."""
    m, n = J.shape
    G, Xt = W[0, :m, :m], W[1, :m, :n]
    _gram(J, J, G)
    if not solve(G, J[:, :], Xt, W[2]):  # [:, :]: solve's one specialisation (A, A, A, C)
        return False
    _transpose_into(Xt, out)
    return _bounded(out)


@kernel
def cholesky(A, L):
    """L (k, k) lower triangular with L L^T = A for a symmetric A (its lower triangle is read;
    L's upper triangle is left as it was); False unless every pivot is positive (A not
    positive definite, or NaN)."""
    k = A.shape[0]
    for j in range(k):
        s = A[j, j]
        for p in range(j):
            s -= L[j, p] * L[j, p]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, k):
            s = A[i, j]
            for p in range(j):
                s -= L[i, p] * L[j, p]
            L[i, j] = s / d
    return True


@kernel
def cholesky_solve(L, B, X):
    """X = A^-1 B for A = L L^T (:func:`cholesky`), B (k, r): forward then back substitution,
    column by column; X may be B itself."""
    k, r = L.shape[0], B.shape[1]
    for j in range(r):
        for i in range(k):  # L z = b
            s = B[i, j]
            for p in range(i):
                s -= L[i, p] * X[p, j]
            X[i, j] = s / L[i, i]
        for i in range(k - 1, -1, -1):  # L^T x = z
            s = X[i, j]
            for p in range(i + 1, k):
                s -= L[p, i] * X[p, j]
            X[i, j] = s / L[i, i]


@kernel
def operational_factors(J, M, Jt, MJ, LM, Lam, LL, with_lam):
    """The factors every solve with M or Lambda = J M^-1 J^T shares: LM = chol(M),
    MJ = M^-1 Jt (Jt (n, r): J^T in its m first columns, any further columns solved alike)
    and, ``with_lam``, Lam = J M^-1 J^T and LL = chol(Lam) (lower triangles); False where a
    factorisation fails (the validated path decides)."""
    m = J.shape[0]
    if not cholesky(M, LM):
        return False
    cholesky_solve(LM, Jt, MJ)
    if not with_lam:
        return True
    for k in range(m):
        for kk in range(k + 1):
            s = 0.0
            for j in range(J.shape[1]):
                s += J[k, j] * MJ[j, kk]
            Lam[k, kk] = s
    return cholesky(Lam, LL)


@kernel
def dynamically_consistent_factored(MJ, LL, out):
    """out = M^-1 J^T (J M^-1 J^T)^-1 = MJ Lambda^-1 from the factors
    (:func:`operational_factors`): row i solves Lambda x = MJ[i] (Lambda is symmetric)."""
    cholesky_solve(LL, MJ.T, out.T)
    return _bounded(out)


@kernel
def dynamically_consistent_inverse(J, M, out, W):
    """out = M^-1 J^T (J M^-1 J^T)^-1, shape (n, m)."""
    m, n = J.shape
    Jt, MJ = W[0, :n, :m], W[1, :n, :m]
    _transpose_into(J, Jt)
    return (operational_factors(J, M, Jt, MJ, W[2], W[3, :m, :m], W[4, :m, :m], np.True_)
            and dynamically_consistent_factored(MJ, W[4, :m, :m], out))


@kernel
def damped_least_squares(J, damping, out, W):
    """out = J^T (J J^T + damping^2 I)^-1 (defined everywhere)."""
    m, n = J.shape
    G, Xt = W[0, :m, :m], W[1, :m, :n]
    _gram(J, J, G)
    for i in range(m):
        G[i, i] += damping * damping
    if not solve(G, J[:, :], Xt, W[2]):  # [:, :]: solve's one specialisation (A, A, A, C)
        return False
    _transpose_into(Xt, out)
    return True


@kernel
def _extended(J, Dh, Jbar):
    m, n = J.shape
    for j in range(n):
        for i in range(m):
            Jbar[i, j] = J[i, j]
        for i in range(n - m):
            Jbar[m + i, j] = Dh[i, j]


@kernel
def extended_jacobian_inverse(J, Dh, out, W):
    """out = the m first columns of [J; Dh]^-1, shape (n, m)."""
    m, n = J.shape
    Jbar, E = W[0, :n, :n], W[1, :n, :m]
    _extended(J, Dh, Jbar)
    E[:, :] = 0.0
    for i in range(m):
        E[i, i] = 1.0
    if not solve(Jbar, E, out[:, :], W[2]):  # as in pseudo_inverse
        return False
    return _bounded(out)


@kernel
def extended_velocity(J, Dh, v, out, W):
    """out = q' with [J; Dh] q' = [v; 0]; False where |q'|^2 >= 1e12 or a pivot vanishes."""
    m, n = J.shape
    Jbar, rhs, X = W[0, :n, :n], W[1, :n, :1], W[3, :n, :1]
    _extended(J, Dh, Jbar)
    for i in range(n):
        rhs[i, 0] = v[i] if i < m else 0.0
    if not solve(Jbar, rhs, X, W[2]):
        return False
    s = 0.0
    for i in range(n):
        out[i] = X[i, 0]
        s += X[i, 0] * X[i, 0]
    return s < 1e12


@kernel
def leakage(J, M, Jinv, W):
    """delta = |J M^-1 (I - J^T J#^T)|_F^2 (:func:`factored_leakage`)."""
    m, n = J.shape
    Jt, MinvJt = W[0, :n, :m], W[1, :n, :m]
    _transpose_into(J, Jt)
    if not operational_factors(J, M, Jt, MinvJt, W[2], W[3], W[3], np.False_):
        return np.inf
    return factored_leakage(J, MinvJt, Jinv, W[3, :m, :m])


@kernel
def factored_leakage(J, MinvJt, Jinv, AJt):
    """delta = |A - (A J^T) J#^T|_F^2 with A = J M^-1 = MinvJt^T; AJt (m, m) is scratch."""
    m, n = J.shape
    for i in range(m):  # AJt = A J^T
        for j in range(m):
            s = 0.0
            for k in range(n):
                s += MinvJt[k, i] * J[j, k]
            AJt[i, j] = s
    total = 0.0
    for i in range(m):
        for k in range(n):
            s = MinvJt[k, i]
            for j in range(m):
                s -= AJt[i, j] * Jinv[k, j]
            total += s * s
    return total


@kernel
def factored_conditioning(A, U):
    """Hadamard's ratio ``det(A)^2 / prod_i |a_i|^2`` of a square A from its eliminated copy U
    (what :func:`solve` leaves in its scratch: det A = +-prod U_ii): no second elimination. It
    equals :func:`conditioning` up to rounding, so callers use it to clear rows far above the
    floor and take :func:`conditioning` near it."""
    k = A.shape[0]
    ratio = 1.0
    for i in range(k):
        s = 0.0
        for j in range(k):
            s += A[i, j] * A[i, j]
        if not s > 0:
            return 0.0
        ratio *= U[i, i] * U[i, i] / s
    return ratio


@kernel
def conditioning(J, Dh, extended, W):
    """``det(A A^T) / prod_i (a_i . a_i)`` of A = [J; Dh] (``extended``) or J (k its rows), as
    :func:`ikgym.inverses.checks.conditioning`; the determinant of the row-normalised Gram
    matrix by elimination."""
    m, n = J.shape
    k = n if extended else m
    A, G = W[0, :k, :n], W[1, :k, :k]
    if extended:
        _extended(J, Dh, A)
    else:
        for i in range(m):
            for j in range(n):
                A[i, j] = J[i, j]
    _gram(A, A, G)
    for i in range(k):
        if not G[i, i] > 0:
            return 0.0
    for i in range(k):  # unit rows: G_ij / sqrt(G_ii G_jj), the diagonal last
        for j in range(k):
            if i != j:
                G[i, j] /= np.sqrt(G[i, i] * G[j, j])
    for i in range(k):
        G[i, i] = 1.0
    det = 1.0
    for c in range(k):
        p = c
        for i in range(c + 1, k):
            if abs(G[i, c]) > abs(G[p, c]):
                p = i
        if G[p, c] == 0.0:
            return 0.0
        if p != c:
            det = -det
            for j in range(k):
                G[c, j], G[p, j] = G[p, j], G[c, j]
        det *= G[c, c]
        for i in range(c + 1, k):
            f = G[i, c] / G[c, c]
            for j in range(c + 1, k):
                G[i, j] -= f * G[c, j]
    return min(max(det, 0.0), 1.0)
