"""Null-space basis W through the Cholesky factor of M (paper Section 4.1)."""

from __future__ import annotations

import numpy as np

from . import checks
from .checks import RCOND


def _T(a: np.ndarray) -> np.ndarray:
    return np.swapaxes(a, -1, -2)


def kernel_cofactor(S: np.ndarray) -> np.ndarray:
    """For S of shape (..., m, m+1): the generalized cross product z, z_i = (-1)^(m+i) det S_{-i}.

    S z = 0 and det [S; z^T] = |z|^2 > 0, so z is a kernel vector whose orientation is fixed.
    """
    m, n = S.shape[-2:]
    keep = np.array([[j for j in range(n) if j != i] for i in range(n)])  # (n, m)
    minors = np.moveaxis(S[..., :, keep], -3, -2)  # (..., n, m, m): columns i removed
    sign = (-1.0) ** (m + np.arange(n))  # 0-based i: (-1)^((m+1) + (i+1))
    return sign * np.linalg.det(minors)


def null_space_basis(J, M, rcond: float = RCOND) -> np.ndarray:
    """W(q) = M^{-1} K(q) with J W = 0 (eq. (15)) and W^T M W = I_s (eq. (16)), shape (..., n, s).

    Paper Section 4.1: M = T^T T (Cholesky), S = J T^{-1}, Z an orthonormal basis of ker S
    (eq. (19)), W = T^{-1} Z.

    Orientation, so that W is continuous in q on the regular set:

    * s = 1: Z is the normalised generalized cross product of the rows of S, hence
      det [S; Z^T] > 0 and det [J; W^T M] = det [S; Z^T] det T > 0.
    * s > 1: Z is the orthonormal basis of ker S closest (in the Frobenius norm) to T E, where
      E holds the last s columns of I_n, i.e. Z = Z0 U V^T from the SVD Z0^T T E = U Sigma V^T.
      It is continuous wherever Z0^T T E is non-singular.
    """
    J = checks.jacobian(J)
    m, n = J.shape[-2:]
    M = checks.matrix(M, "M", n, n)
    checks.full_row_rank(J, "J", rcond)
    L = checks.cholesky(M, "M")  # M = L L^T, T = L^T
    S = _T(np.linalg.solve(L, _T(J)))  # S = J T^{-1} = J L^{-T}
    if n - m == 1:
        z = kernel_cofactor(S)
        Z = (z / np.linalg.norm(z, axis=-1, keepdims=True))[..., None]
    else:
        Z0 = _T(np.linalg.svd(S, full_matrices=True)[2][..., m:, :])  # (..., n, s)
        E = np.eye(n)[:, m:]
        U, _, Vh = np.linalg.svd(_T(Z0) @ _T(L) @ E)
        Z = Z0 @ U @ Vh
    return np.linalg.solve(_T(L), Z)
