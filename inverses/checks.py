"""Shape, finiteness and rank checks shared by the inverses (batched, cheap on regular input)."""

from __future__ import annotations

import numpy as np

from . import small
from .exceptions import NotPositiveDefiniteError, SingularConfigurationError

#: default bound on sigma_min / sigma_max below which a matrix counts as singular
RCOND = 1e-8
#: floor of :func:`conditioning` below which an env step counts a configuration as singular
#: (about sigma_min / sigma_max < 1e-6 for one small singular value; far above rounding)
CONDITION_FLOOR = 1e-12


def matrix(value, name: str, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    """``value`` as a finite float array of shape ``(..., rows, cols)``."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a numeric array, got {type(value).__name__}") from err
    if a.ndim < 2:
        raise ValueError(f"{name} must have shape (..., rows, cols), got shape {a.shape}")
    if (rows is not None and a.shape[-2] != rows) or (cols is not None and a.shape[-1] != cols):
        r, c = ("rows" if rows is None else rows), ("cols" if cols is None else cols)
        want = f"(..., {r}, {c})"
        raise ValueError(f"{name} must have shape {want}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite; it holds NaN or inf")
    return a


def jacobian(J) -> np.ndarray:
    """A task Jacobian of a redundant or square manipulator: shape ``(..., m, n)``, m <= n.

    >>> jacobian(np.zeros((3, 2)))
    Traceback (most recent call last):
    ...
    ValueError: J must be (..., m, n) with m <= n, got shape (3, 2)
    """
    J = matrix(J, "J")
    if J.shape[-2] > J.shape[-1]:
        raise ValueError(f"J must be (..., m, n) with m <= n, got shape {J.shape}")
    return J


def unit_scale(A: np.ndarray, even: bool = False) -> np.ndarray:
    """Per matrix of the batch, the power of two 2^-e, shape (..., 1, 1), that brings max |A| into
    [1/4, 1): factorising A 2^-e instead of A keeps Gram matrices, determinants and Cholesky
    factors clear of overflow and underflow whatever the units (J at 1e200 or 1e-200), and is
    exact (only exponents change), so sigma_min / sigma_max and every rank decision are the
    same. ``even`` makes e even, so that the square root of the scale is exact too (weights M).

    >>> print(unit_scale(np.array([[3.0, 0.0], [0.0, 1e-3]]))[0, 0])
    0.25
    """
    entries = np.abs(A).reshape(A.shape[:-2] + (-1,))
    top = entries[..., 0].copy()  # max |A| by a loop over the k entries: a numpy reduction
    for j in range(1, entries.shape[-1]):  # over two tiny axes costs 9x more (as in small.py)
        np.maximum(top, entries[..., j], out=top)
    _, e = np.frexp(top[..., None, None])
    if even:
        e = 2 * ((e + 1) // 2)
    return np.ldexp(1.0, -e)


def _bound_clears(A: np.ndarray, rcond: float) -> np.ndarray:
    """Cheap sufficient test of sigma_min / sigma_max >= rcond, with G = A A^T (m x m):
    lambda_min / lambda_max >= det G / tr(G)^m. The computed ratio carries a rounding error of
    order (m + n) eps, larger than rcond^2 = 1e-16, so it clears only above that margin."""
    m, n = A.shape[-2:]
    G = small.gram(A)
    tr = np.trace(G, axis1=-2, axis2=-1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        bound = small.det(G) / tr**m
    return np.atleast_1d(bound >= rcond**2 + 100.0 * (m + n) * np.finfo(float).eps)


def _sigma_ratio(A: np.ndarray):
    """Smallest singular value and sigma_min / sigma_max (0 for A = 0), batched."""
    sv = np.linalg.svd(A, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        return sv[..., -1], np.where(sv[..., 0] > 0, sv[..., -1] / sv[..., 0], 0.0)


def conditioning(A: np.ndarray) -> np.ndarray:
    """``det(A A^T) / prod_i (a_i . a_i)`` over the batch of A (..., m, n), a_i its rows
    (Hadamard's ratio): in [0, 1], 1 where the rows are orthogonal, 0 where A is rank deficient
    (or has a zero row), unchanged when any row is scaled (units of a task row, c -> lambda c
    of Dh).

    >>> conditioning(np.array([[[2.0, 0.0, 0.0], [0.0, 5.0, 0.0]],
    ...                        [[1.0, 0.0, 0.0], [1e-3, 0.0, 0.0]]]))
    array([1., 0.])
    """
    G = small.gram(A)
    rows = np.prod(np.diagonal(G, axis1=-2, axis2=-1), axis=-1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        c = small.det(G) / rows
    return np.where(rows > 0, np.clip(c, 0.0, 1.0), 0.0)


def regular_mask(A: np.ndarray, rcond: float = RCOND) -> np.ndarray:
    """Boolean mask over the batch of A (..., m, n): True where sigma_min / sigma_max >= rcond.

    >>> regular_mask(np.array([[[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]],
    ...                        [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]]))
    array([ True, False])
    """
    ok = _bound_clears(A, rcond).reshape(A.shape[:-2] or (1,))
    suspect = ~ok
    if np.any(suspect):
        A_ = A.reshape(ok.shape + A.shape[-2:])
        ok[suspect] = _sigma_ratio(A_[suspect])[1] >= rcond
    return ok.reshape(A.shape[:-2])


def full_row_rank(A: np.ndarray, name: str, rcond: float = RCOND, units=None) -> None:
    """Raise :class:`SingularConfigurationError` where sigma_min(A) / sigma_max(A) < rcond.

    Only the entries that fail the cheap test of :func:`_bound_clears` get an SVD. ``units``
    (from :func:`unit_scale`, shape (..., 1, 1)) is the factor A was brought to unit size by:
    the error then reports sigma_min of A / units, the caller's matrix.

    >>> full_row_rank(np.array([[1.0, 0.0], [0.0, 1e-9]]), "J")
    Traceback (most recent call last):
    ...
    ikgym.inverses.exceptions.SingularConfigurationError: J is singular: ... 1.000e-09 ...
    """
    clears = _bound_clears(A, rcond)
    if np.all(clears):
        return
    batch = np.broadcast_shapes(clears.shape, A.shape[:-2]) if A.ndim > 2 else (1,)
    suspect = ~np.broadcast_to(clears, batch)
    sigma, ratio = _sigma_ratio(np.broadcast_to(A, batch + A.shape[-2:])[suspect])
    worst = int(np.argmin(ratio))
    if ratio[worst] < rcond:
        index = tuple(int(i) for i in np.argwhere(suspect)[worst]) if A.ndim > 2 else ()
        unit = 1.0 if units is None else np.broadcast_to(units, A.shape[:-2] + (1, 1))[index].item()
        raise SingularConfigurationError(name, index, float(sigma[worst]) / unit,
                                         float(ratio[worst]), rcond)


def cholesky(G: np.ndarray, name: str) -> np.ndarray:
    """Lower Cholesky factor L (G = L L^T), or :class:`NotPositiveDefiniteError`.

    >>> cholesky(np.diag([4.0, 9.0]), "M")
    array([[2., 0.],
           [0., 3.]])
    >>> cholesky(np.diag([4.0, -1.0]), "M")
    Traceback (most recent call last):
    ...
    ikgym.inverses.exceptions.NotPositiveDefiniteError: M must be ... eigenvalue -1.000e+00
    """
    if np.max(np.abs(G - np.swapaxes(G, -1, -2))) > 1e-10 * np.max(np.abs(G)) + 1e-12:
        raise ValueError(f"{name} must be symmetric")
    try:
        return small.cholesky(G)
    except np.linalg.LinAlgError:
        eig = np.linalg.eigvalsh(G)[..., 0]
        index = tuple(int(i) for i in np.unravel_index(np.argmin(eig), eig.shape))
        raise NotPositiveDefiniteError(name, index, float(np.min(eig))) from None
