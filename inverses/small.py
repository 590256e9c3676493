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


def transpose(a: np.ndarray) -> np.ndarray:
    """A^T over the batch: the last two axes swapped.

    >>> transpose(np.zeros((5, 2, 3))).shape
    (5, 3, 2)
    """
    return np.swapaxes(a, -1, -2)


def _last(a: np.ndarray) -> np.ndarray:
    """View with the two matrix axes first, so that entry [i, j] is a whole batch."""
    return np.moveaxis(a, (-2, -1), (0, 1))


def _back(a: np.ndarray) -> np.ndarray:
    return np.moveaxis(a, (0, 1), (-2, -1))


def cholesky(A: np.ndarray) -> np.ndarray:
    """Lower L with A = L L^T (A symmetric positive definite), shape (..., k, k).

    Raises ``np.linalg.LinAlgError`` where a pivot is not positive, as numpy.linalg does.

    >>> A = np.broadcast_to([[4.0, 2.0], [2.0, 5.0]], (10, 2, 2))  # a batch of ten
    >>> cholesky(A)[0]
    array([[2., 0.],
           [1., 2.]])
    """
    k = A.shape[-1]
    if k > SMALL or A.ndim == 2:  # one matrix: a single LAPACK call is the cheaper
        return np.linalg.cholesky(A)
    a = _last(np.asarray(A, dtype=float))
    L = np.zeros(a.shape)
    for j in range(k):
        d = a[j, j] - sum(L[j, p] ** 2 for p in range(j))
        if not np.all(d > 0):
            raise np.linalg.LinAlgError("Matrix is not positive definite")
        L[j, j] = np.sqrt(d)
        for i in range(j + 1, k):
            L[i, j] = (a[i, j] - sum(L[i, p] * L[j, p] for p in range(j))) / L[j, j]
    return _back(L)


def _substitute(T: np.ndarray, B: np.ndarray, order) -> np.ndarray:
    """X with T X = B for triangular T, solving the rows in ``order``."""
    batch = np.broadcast_shapes(T.shape[:-2], B.shape[:-2])
    t, b = _last(T), _last(np.broadcast_to(B, batch + B.shape[-2:]))
    X = np.empty(b.shape)
    done: list[int] = []
    for i in order:
        acc = b[i] - sum(t[i, j] * X[j] for j in done)
        X[i] = acc / t[i, i]
        done.append(i)
    return _back(X)


def solve_lower(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X with L X = B, L lower triangular (..., k, k), B (..., k, r): forward substitution.

    >>> L = np.broadcast_to([[2.0, 0.0], [1.0, 2.0]], (3, 2, 2))
    >>> solve_lower(L, np.array([[2.0], [5.0]]))[0]
    array([[1.],
           [2.]])
    """
    if L.ndim == 2 and B.ndim == 2:
        return np.linalg.solve(L, B)
    return _substitute(L, B, range(L.shape[-1]))


def solve_upper(U: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X with U X = B, U upper triangular (..., k, k), B (..., k, r): back substitution.

    >>> U = np.broadcast_to([[2.0, 1.0], [0.0, 2.0]], (3, 2, 2))
    >>> solve_upper(U, np.array([[4.0], [4.0]]))[0]
    array([[1.],
           [2.]])
    """
    if U.ndim == 2 and B.ndim == 2:
        return np.linalg.solve(U, B)
    return _substitute(U, B, reversed(range(U.shape[-1])))


def qr(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Thin QR of a tall A (..., n, m), n >= m, by modified Gram-Schmidt with one
    re-orthogonalisation pass ("twice is enough": Q^T Q = I to rounding, whatever cond(A)).
    Q (..., n, m), R (..., m, m). Rank deficiency gives zero pivots; callers check rank first.

    >>> A = np.random.default_rng(0).normal(size=(4, 3, 2))
    >>> Q, R = qr(A)
    >>> bool(np.allclose(Q @ R, A)), bool(np.allclose(transpose(Q) @ Q, np.eye(2)))
    (True, True)
    """
    n, m = A.shape[-2:]
    if m > SMALL or A.ndim == 2:
        Q, R = np.linalg.qr(A)
        sign = np.where(np.diagonal(R, axis1=-2, axis2=-1) < 0, -1.0, 1.0)  # R_jj >= 0
        return Q * sign[..., None, :], R * sign[..., :, None]
    cols = [np.array(c) for c in np.moveaxis(np.asarray(A, dtype=float), -1, 0)]  # (..., n)
    R = np.zeros((m, m) + A.shape[:-2])
    for j in range(m):
        for _ in range(2):
            for i in range(j):  # MGS: project out the finished columns one by one
                r = np.sum(cols[i] * cols[j], axis=-1)
                R[i, j] += r
                cols[j] -= r[..., None] * cols[i]
        R[j, j] = np.sqrt(np.sum(cols[j] ** 2, axis=-1))
        with np.errstate(divide="ignore", invalid="ignore"):
            cols[j] /= R[j, j][..., None]
    return np.stack(cols, axis=-1), _back(R)


def gram(A: np.ndarray) -> np.ndarray:
    """A A^T, shape (..., m, m), entry by entry over the batch (A is (..., m, n), m small).

    >>> gram(np.broadcast_to([[1.0, 2.0, 0.0], [0.0, 1.0, 1.0]], (4, 2, 3)))[0]
    array([[5., 2.],
           [2., 2.]])
    """
    m, n = A.shape[-2:]
    if m > SMALL or A.ndim == 2:
        return A @ np.swapaxes(A, -1, -2)
    a = _last(A)
    G = np.empty((m, m) + A.shape[:-2])
    for i in range(m):
        for j in range(i + 1):
            G[i, j] = G[j, i] = sum(a[i, k] * a[j, k] for k in range(n))
    return _back(G)


def det(A: np.ndarray) -> np.ndarray:
    """Determinant, closed form for k <= 3, numpy.linalg otherwise.

    >>> det(np.array([[[2.0, 1.0], [1.0, 3.0]], [[1.0, 2.0], [2.0, 4.0]]]))
    array([5., 0.])
    """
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
