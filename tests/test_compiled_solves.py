"""The compiled Cholesky solves and the factors the dynamic kernel shares between its solves
(ikgym.inverses.compiled), against numpy.linalg and the numpy inverses."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ikgym.inverses import compiled as inv
from ikgym.inverses import dynamically_consistent_inverse
from ikgym.inverses.leakage import leakage


def _spd_and_jacobian(seed: int, n: int, m: int):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    return A @ A.T + 0.1 * np.eye(n), rng.normal(size=(m, n))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 7), st.integers(1, 3))
def test_cholesky_solve_equals_numpy(seed, n, r):
    M, _ = _spd_and_jacobian(seed, n, 1)
    B = np.random.default_rng(seed + 1).normal(size=(n, r))
    L, X = np.zeros((n, n)), np.empty((n, r))
    assert inv.cholesky(M, L)
    np.testing.assert_allclose(np.tril(L), np.linalg.cholesky(M), rtol=1e-12, atol=1e-12)
    inv.cholesky_solve(L, B, X)
    np.testing.assert_allclose(X, np.linalg.solve(M, B), rtol=1e-10, atol=1e-12)
    inv.cholesky_solve(L, B, B)  # in place
    np.testing.assert_allclose(B, X, rtol=0, atol=0)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 7), st.data())
def test_the_shared_factors_give_the_dc_inverse_and_the_leakage(seed, n, data):
    m = data.draw(st.integers(1, n - 1))
    M, J = _spd_and_jacobian(seed, n, m)
    Jt, MJ, LM = np.ascontiguousarray(J.T), np.empty((n, m)), np.empty((n, n))
    Lam, LL, out, AJt = np.empty((m, m)), np.empty((m, m)), np.empty((n, m)), np.empty((m, m))
    assert inv.operational_factors(J, M, Jt, MJ, LM, Lam, LL, True)
    np.testing.assert_allclose(MJ, np.linalg.solve(M, J.T), rtol=1e-10, atol=1e-12)
    assert inv.dynamically_consistent_factored(MJ, LL, out)
    expected = dynamically_consistent_inverse(J, M)
    np.testing.assert_allclose(out, expected, rtol=1e-9, atol=1e-11)
    W = inv.work(n)  # the stand-alone kernels agree with the factored ones
    Jinv = np.empty((n, m))
    assert inv.dynamically_consistent_inverse(J, M, Jinv, W)
    np.testing.assert_allclose(Jinv, out, rtol=1e-12, atol=1e-13)
    pinv = np.linalg.pinv(J)  # a leaking inverse: delta > 0 for it
    delta = inv.factored_leakage(J, MJ, pinv, AJt)
    assert abs(delta - float(leakage(J, M, pinv))) <= 1e-9 * max(1.0, delta)
    assert abs(inv.leakage(J, M, pinv, W) - delta) <= 1e-12 * max(1.0, delta)


def test_the_factors_fail_where_lambda_or_m_is_singular():
    M, J = _spd_and_jacobian(0, 3, 2)
    J[1] = 0.0  # rank 1: J M^-1 J^T is singular (its last pivot exactly 0)
    args = (np.ascontiguousarray(J.T), np.empty((3, 2)), np.empty((3, 3)), np.empty((2, 2)),
            np.empty((2, 2)))
    assert not inv.operational_factors(J, M, *args[:3], *args[3:], True)
    assert inv.operational_factors(J, M, *args[:3], *args[3:], False)  # M alone factors
    assert not inv.operational_factors(J, -M, *args[:3], *args[3:], False)
    assert not inv.cholesky(np.full((2, 2), np.nan), np.empty((2, 2)))
