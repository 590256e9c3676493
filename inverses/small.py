"""Batched factorisations of small matrices, vectorised over the batch instead of per matrix.

numpy.linalg calls LAPACK once per matrix, which for the 2x2 to 4x4 matrices of this package
costs far more than the arithmetic (about 0.3 us per matrix and call). For k <= SMALL these
kernels loop over the k^2 entries and let each operation run over the whole batch at once: the
same algorithms (unblocked Cholesky, substitution, modified Gram-Schmidt), many times faster for
large batches. Larger matrices go to numpy.linalg.
"""

from __future__ import annotations

import numpy as np

SMALL = 6


def cholesky(A: np.ndarray) -> np.ndarray:
    """Lower L with A = L L^T (A symmetric positive definite), shape (..., k, k).

    Raises ``np.linalg.LinAlgError`` where a pivot is not positive, as numpy.linalg does.
    """
    k = A.shape[-1]
    if k > SMALL or A.ndim == 2:  # one matrix: a single LAPACK call is the cheaper
        return np.linalg.cholesky(A)
    L = np.zeros_like(A, dtype=float)
    for j in range(k):
        d = A[..., j, j] - np.sum(L[..., j, :j] ** 2, axis=-1)
        if not np.all(d > 0):
            raise np.linalg.LinAlgError("Matrix is not positive definite")
        L[..., j, j] = np.sqrt(d)
        for i in range(j + 1, k):
            L[..., i, j] = (A[..., i, j] - np.sum(L[..., i, :j] * L[..., j, :j], axis=-1)) \
                / L[..., j, j]
    return L


def solve_lower(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X with L X = B, L lower triangular (..., k, k), B (..., k, r): forward substitution."""
    k = L.shape[-1]
    if L.ndim == 2 and B.ndim == 2:
        return np.linalg.solve(L, B)
    batch = np.broadcast_shapes(L.shape[:-2], B.shape[:-2])
    X = np.zeros(batch + B.shape[-2:])
    for i in range(k):
        acc = B[..., i, :] - np.einsum("...j,...jr->...r", L[..., i, :i], X[..., :i, :])
        X[..., i, :] = acc / L[..., i, i, None]
    return X


def solve_upper(U: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X with U X = B, U upper triangular (..., k, k), B (..., k, r): back substitution."""
    k = U.shape[-1]
    if U.ndim == 2 and B.ndim == 2:
        return np.linalg.solve(U, B)
    batch = np.broadcast_shapes(U.shape[:-2], B.shape[:-2])
    X = np.zeros(batch + B.shape[-2:])
    for i in reversed(range(k)):
        acc = B[..., i, :] - np.einsum("...j,...jr->...r", U[..., i, i + 1:], X[..., i + 1:, :])
        X[..., i, :] = acc / U[..., i, i, None]
    return X


def qr(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Thin QR of a tall A (..., n, m), n >= m, by modified Gram-Schmidt with one
    re-orthogonalisation pass ("twice is enough": Q^T Q = I to rounding, whatever cond(A)).
    Q (..., n, m), R (..., m, m). Rank deficiency gives zero pivots; callers check rank first.
    """
    n, m = A.shape[-2:]
    if m > SMALL or A.ndim == 2:
        Q, R = np.linalg.qr(A)
        sign = np.where(np.diagonal(R, axis1=-2, axis2=-1) < 0, -1.0, 1.0)  # R_jj >= 0
        return Q * sign[..., None, :], R * sign[..., :, None]
    Q = np.array(A, dtype=float, copy=True)
    R = np.zeros(A.shape[:-2] + (m, m))
    for j in range(m):
        for _ in range(2):
            for i in range(j):  # MGS: project out the finished columns one by one
                r = np.sum(Q[..., :, i] * Q[..., :, j], axis=-1)
                R[..., i, j] += r
                Q[..., :, j] -= r[..., None] * Q[..., :, i]
        R[..., j, j] = np.sqrt(np.sum(Q[..., :, j] ** 2, axis=-1))
        with np.errstate(divide="ignore", invalid="ignore"):
            Q[..., :, j] /= R[..., j, j, None]
    return Q, R


def det(A: np.ndarray) -> np.ndarray:
    """Determinant, closed form for k <= 3, numpy.linalg otherwise."""
    k = A.shape[-1]
    if k == 1:
        return A[..., 0, 0]
    if k == 2:
        return A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] * A[..., 1, 0]
    if k == 3:
        return (A[..., 0, 0] * (A[..., 1, 1] * A[..., 2, 2] - A[..., 1, 2] * A[..., 2, 1])
                - A[..., 0, 1] * (A[..., 1, 0] * A[..., 2, 2] - A[..., 1, 2] * A[..., 2, 0])
                + A[..., 0, 2] * (A[..., 1, 0] * A[..., 2, 1] - A[..., 1, 1] * A[..., 2, 0]))
    return np.linalg.det(A)
