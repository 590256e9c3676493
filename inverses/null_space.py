"""Null-space basis W through the Cholesky factor of M (paper Section 4.1)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import checks, small
from .checks import RCOND
from .small import transpose as _T

#: orientations of W for s = 1 (see :func:`null_space_basis`)
ORIENTATIONS = ("continuous", "echelon")



def kernel_cofactor(S: np.ndarray) -> np.ndarray:
    """For S of shape (..., m, m+1): the generalized cross product z, z_i = (-1)^(m+i) det S_{-i}.

    S z = 0 and det [S; z^T] = |z|^2 > 0, so z is a kernel vector whose orientation is fixed.
    """
    m, n = S.shape[-2:]
    keep = np.array([[j for j in range(n) if j != i] for i in range(n)])  # (n, m)
    minors = np.moveaxis(S[..., :, keep], -3, -2)  # (..., n, m, m): columns i removed
    sign = (-1.0) ** (m + np.arange(n))  # 0-based i: (-1)^((m+1) + (i+1))
    return sign * small.det(minors)


def _orthonormal_kernel(S: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Z with S Z = 0, Z^T Z = I_s, oriented as documented in :func:`null_space_basis`."""
    m, n = S.shape[-2:]
    if n - m == 1:
        z = kernel_cofactor(S)
        return (z / np.linalg.norm(z, axis=-1, keepdims=True))[..., None]
    Z0 = _T(np.linalg.svd(S, full_matrices=True)[2][..., m:, :])  # (..., n, s)
    U, _, Vh = np.linalg.svd(_T(Z0) @ T @ np.eye(n)[:, m:])
    return Z0 @ U @ Vh


def _echelon(W: np.ndarray) -> np.ndarray:
    """Flip each column so that its last non-negligible component is positive."""
    scale = np.max(np.abs(W), axis=-2, keepdims=True)
    significant = np.abs(W) > 1e-12 * scale
    last = W.shape[-2] - 1 - np.argmax(significant[..., ::-1, :], axis=-2)  # (..., s)
    sign = np.sign(np.take_along_axis(W, last[..., None, :], axis=-2))
    return W * np.where(sign == 0, 1.0, sign)


class DCFrame(NamedTuple):
    """What :func:`dynamically_consistent_frame` returns; ``None`` where not asked for.

    >>> J, M = np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 1.0]]), np.diag([1.0, 2.0, 3.0])
    >>> frame = dynamically_consistent_frame(J, M, with_volume=True)
    >>> frame.J_dc.shape, frame.W.shape, bool(np.allclose(J @ frame.W, 0))
    ((3, 2), (3, 1), True)
    """

    J_dc: np.ndarray | None  #: J^DC# = M^-1 J^T (J M^-1 J^T)^-1, (..., n, m)
    W: np.ndarray  #: W = M^-1 K, J W = 0, W^T M W = I_s, (..., n, s)
    volume: np.ndarray | None  #: m(q) = det(J M^-1 J^T), (...,)


def dynamically_consistent_frame(J, M, rcond: float = RCOND, orientation: str = "continuous",
                                 with_volume: bool = False, with_inverse: bool = True) -> DCFrame:
    """E_2 of eq. (10) in one pass: (J^DC#, W) from a single Cholesky factor M = T^T T.

    With S = J T^{-1}: J^DC# = T^{-1} S^+ and W = T^{-1} Z, Z an orthonormal basis of ker S.
    Returns a :class:`DCFrame` (J_dc, W, volume) of shapes (..., n, m), (..., n, s), (...,):
    ``J_dc`` is None without ``with_inverse``, ``volume`` (m(q) = det(J M^-1 J^T) =
    det(S S^T) = prod(diag R)^2, from S^T = Q R) None without ``with_volume``. Any symmetric
    positive definite weight G may stand for M: then J_dc is the G-weighted pseudo-inverse.
    """
    J = checks.jacobian(J)
    m, n = J.shape[-2:]
    M = checks.matrix(M, "M", n, n)
    if orientation not in ORIENTATIONS:
        raise ValueError(f"unknown orientation {orientation!r}; choose one of "
                         f"{', '.join(ORIENTATIONS)}")
    if orientation == "echelon" and n - m != 1:
        raise ValueError(f"orientation='echelon' is defined for s = 1, got s = {n - m}")
    # units out: with a J and b M (powers of two): J^DC# = a (aJ)^DC#, W = sqrt(b) W_(aJ, bM)
    a, b = checks.unit_scale(J), checks.unit_scale(M, even=True)
    J, M = J * a, M * b
    checks.full_row_rank(J, "J", rcond, a)
    L = checks.cholesky(M, "M")  # M = L L^T, T = L^T
    St = small.solve_lower(L, _T(J))  # S^T = T^{-T} J^T
    Z = _orthonormal_kernel(_T(St), _T(L))
    if not with_inverse:  # W alone (null_space_basis): no QR, one substitution
        W = small.solve_upper(_T(L), Z) * np.sqrt(b)
        return DCFrame(None, _echelon(W) if orientation == "echelon" else W, None)
    Q, R = small.qr(St)
    S_pinv = _T(small.solve_upper(R, _T(Q)))  # S^+ = S^T (S S^T)^-1 = Q R^-T
    X = small.solve_upper(_T(L), np.concatenate([S_pinv, Z], axis=-1))
    J_dc, W = X[..., :m] * a, X[..., m:] * np.sqrt(b)
    W = _echelon(W) if orientation == "echelon" else W
    volume = None
    if with_volume:
        units = (np.log2(b) - 2 * np.log2(a))[..., 0, 0].astype(int) * m  # (b / a^2)^m = 2^units
        volume = np.ldexp(np.prod(np.diagonal(R, axis1=-2, axis2=-1), axis=-1) ** 2, units)
    return DCFrame(J_dc, W, volume)


def aligned_to(W: np.ndarray, Dh: np.ndarray) -> np.ndarray:
    """The basis W R (R orthogonal, s x s) of the same null space for which Dh W R is symmetric
    positive semi-definite: R = V U^T from Dh W = U Sigma V^T, the orthogonal polar factor of
    (Dh W)^T (orthogonal Procrustes; it maximises tr(Dh W R)). Depends on W only through W W^T,
    hence not on the choice of W, and is continuous wherever Dh W is non-singular, i.e.
    wherever [J; Dh] is (W spans ker J).

    >>> W = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    >>> Dh = np.array([[0.0, 2.0, 0.0], [1.0, 0.0, 0.0]])
    >>> X = Dh @ aligned_to(W, Dh)
    >>> bool(np.allclose(X, X.T)), bool(np.all(np.linalg.eigvalsh(X) >= 0))
    (True, True)
    """
    X = Dh @ W
    if X.shape[-1] == 1:
        return W * np.where(X < 0, -1.0, 1.0)
    return W @ procrustes_rotation(X)


def procrustes_rotation(X: np.ndarray) -> np.ndarray:
    """The orthogonal R (s x s) maximising tr(X R), for which X R is symmetric positive
    semi-definite: R = V U^T from X = U Sigma V^T (closed form for s <= 2), ``(..., s, s)``.

    >>> X = np.array([[0.0, 2.0], [1.0, 0.0]])
    >>> XR = X @ procrustes_rotation(X)
    >>> bool(np.allclose(XR, XR.T)), bool(np.all(np.linalg.eigvalsh(XR) >= 0))
    (True, True)
    """
    if X.shape[-1] == 1:
        return np.where(X < 0, -1.0, 1.0)
    if X.shape[-1] == 2:
        return _polar_2x2(X, transpose=True)
    U, _, Vt = np.linalg.svd(X)
    return _T(Vt) @ _T(U)


def _polar_2x2(X: np.ndarray, transpose: bool = False) -> np.ndarray:
    """U V^T of X = U Sigma V^T for 2 x 2 matrices, in closed form (or its transpose V U^T,
    contiguous): the orthogonal R that maximises tr(R^T X), the rotation (a + d, b - c;
    c - b, a + d) / r or the reflection (a - d, b + c; b + c, d - a) / r', whichever has the
    larger norm r (= tr(R^T X))."""
    a, b, c, d = X[..., 0, 0], X[..., 0, 1], X[..., 1, 0], X[..., 1, 1]
    p, q = a + d, c - b  # rotation by atan2(q, p)
    u, v = a - d, b + c  # reflection
    r, r_ = np.hypot(p, q), np.hypot(u, v)
    rot = r >= r_
    with np.errstate(invalid="ignore", divide="ignore"):
        cs, sn = np.where(rot, p / r, u / r_), np.where(rot, q / r, v / r_)
    cs, sn = np.where(np.isfinite(cs), cs, 1.0), np.where(np.isfinite(sn), sn, 0.0)  # X = 0
    out = np.empty(X.shape)
    lower, upper = (1, 0) if not transpose else (0, 1)
    out[..., 0, 0], out[..., lower, upper] = cs, sn
    out[..., upper, lower], out[..., 1, 1] = np.where(rot, -sn, sn), np.where(rot, cs, -cs)
    return out


def null_space_basis(J, M, rcond: float = RCOND, orientation: str = "continuous",
                     reference=None) -> np.ndarray:
    """W(q) = M^{-1} K(q) with J W = 0 (eq. (15)) and W^T M W = I_s (eq. (16)), shape (..., n, s).

    Paper Section 4.1: M = T^T T (Cholesky), S = J T^{-1}, Z an orthonormal basis of ker S
    (eq. (19)), W = T^{-1} Z. W is unique up to W -> W R with R orthogonal (s x s); the choice:

    * s = 1, ``orientation="continuous"`` (default): Z is the normalised generalized cross
      product of the rows of S, so det [S; Z^T] > 0 and det [J; W^T M] = det [S; Z^T] det T > 0;
      W is continuous on every connected regular set.
    * s = 1, ``orientation="echelon"``: the last non-zero component of W is positive, pointwise
      (the convention of a reduced-row-echelon kernel, e.g. Mathematica's ``NullSpace``). W may
      jump sign across a surface. The eq. (14) functional depends on this choice; J^E#, J^DC#
      and the leakage do not.
    * s > 1: Z is the orthonormal basis of ker S closest (Frobenius) to T E, E the last s columns
      of I_n: Z = Z0 U V^T from the SVD Z0^T T E = U Sigma V^T. Continuous wherever Z0^T T E is
      non-singular; that set includes ordinary configurations (for the 4-link planar arm the
      hyperplanes q2 = 0, pi), across which W jumps.
    * ``reference`` (an (..., s, n) array Dh, any s): the basis aligned to it, Dh W symmetric
      positive semi-definite (:func:`aligned_to`): continuous wherever [J; Dh] is regular.

    No rule W = f(J, M) can be continuous on every full-rank J for even s (so for the 4R's
    s = 2 and the Panda position task's s = 4): with M = I and J(u) = [e_1; ...; e_(m-1);
    (0, u)], u on the unit sphere S^s of the last s + 1 coordinates, ker J(u) is the tangent
    space of S^s at u, and the first column of a continuous W would be a nowhere-vanishing
    tangent field on an even-dimensional sphere, which the hairy ball theorem forbids. Some
    regular configurations must therefore carry a jump of any pointwise rule; a continuous W
    needs information beyond (J, M) at q, such as the augmenting map (``reference``). The Ritz
    fit uses exactly that (``fitting.fit``, orientation ``"invariant"``).
    """
    J = checks.jacobian(J)
    W = dynamically_consistent_frame(J, M, rcond, orientation, with_inverse=False).W
    if reference is None:
        return W
    m, n = J.shape[-2:]
    return aligned_to(W, checks.matrix(reference, "reference", n - m, n))
