"""The batched small-matrix kernels agree with numpy.linalg (the independent reference)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ikgym.inverses import small

from conftest import random_spd


@given(k=st.integers(1, 8), seed=st.integers(0, 2**31 - 1), batch=st.sampled_from([(), (5,),
                                                                                   (3, 4)]))
def test_cholesky_and_substitutions_match_numpy(k, seed, batch):
    rng = np.random.default_rng(seed)
    A = random_spd(rng, k, cond=1e4, batch=batch)
    L = small.cholesky(A)
    np.testing.assert_allclose(L, np.linalg.cholesky(A), rtol=1e-9, atol=1e-11)
    B = rng.normal(size=batch + (k, 2))
    np.testing.assert_allclose(L @ small.solve_lower(L, B), B, atol=1e-8)
    U = np.swapaxes(L, -1, -2)
    np.testing.assert_allclose(U @ small.solve_upper(U, B), B, atol=1e-8)


@given(n=st.integers(1, 7), seed=st.integers(0, 2**31 - 1), log_cond=st.floats(0, 8))
def test_qr_is_orthonormal_even_when_ill_conditioned(n, seed, log_cond):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, n + 1))
    U, _ = np.linalg.qr(rng.normal(size=(n, m)))
    V, _ = np.linalg.qr(rng.normal(size=(m, m)))
    A = U @ np.diag(np.logspace(0, -log_cond, m)) @ V
    Q, R = small.qr(A)
    np.testing.assert_allclose(Q @ R, A, atol=1e-13)
    np.testing.assert_allclose(Q.T @ Q, np.eye(m), atol=1e-13)
    assert np.allclose(np.triu(R), R) and np.all(np.diag(R) >= 0)


@pytest.mark.parametrize("k", [1, 2, 3, 4, 5])
def test_det_matches_numpy(k):
    A = np.random.default_rng(k).normal(size=(50, k, k))
    np.testing.assert_allclose(small.det(A), np.linalg.det(A), rtol=1e-10, atol=1e-12)


def test_cholesky_of_an_indefinite_matrix_raises_like_numpy():
    A = np.array([[[2.0, 0.0], [0.0, 1.0]], [[1.0, 2.0], [2.0, 1.0]]])
    with pytest.raises(np.linalg.LinAlgError):
        small.cholesky(A)


@pytest.mark.parametrize("shape", [(2, 3), (4, 2, 3), (5, 3, 4), (2, 2, 1, 6)])
def test_gram_matches_the_matrix_product(shape):
    A = np.random.default_rng(len(shape)).normal(size=shape)
    np.testing.assert_allclose(small.gram(A), A @ np.swapaxes(A, -1, -2), rtol=1e-12, atol=1e-12)
