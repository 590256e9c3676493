"""What makes the s > 1 fits fast: the closed-form 2 x 2 polar factor, the Duffy rule towards a
corner of d >= 2 joints, and the accelerated alternation of the invariant functional (each
against the plain computation it replaces)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.linalg import cho_factor, cho_solve

from ikgym.fitting import Box, fit, functional, make_basis, quadrature, ritz
from ikgym.inverses.null_space import _polar_2x2, aligned_to
from ikgym.robots import PlanarArm

R4 = PlanarArm((1.0, 1.0, 1.0, 1.0), (1.0, 1.0, 1.0, 1.0))


@given(st.lists(st.floats(-10, 10), min_size=4, max_size=4))
def test_closed_form_polar_factor_equals_the_svd_one(entries):
    X = np.array(entries).reshape(2, 2)
    U, sv, Vt = np.linalg.svd(X)
    R = _polar_2x2(X[None])[0]
    np.testing.assert_array_equal(_polar_2x2(X[None], transpose=True)[0], R.T)
    np.testing.assert_allclose(R @ R.T, np.eye(2), atol=1e-12)
    # the maximiser of tr(R^T X) over O(2): its value is the nuclear norm
    assert np.trace(R.T @ X) == pytest.approx(sv.sum(), rel=1e-12, abs=1e-12)
    if sv[1] > 1e-6 * max(sv[0], 1e-300):  # unique where X is regular
        np.testing.assert_allclose(R, U @ Vt, atol=1e-9)


def test_aligned_to_is_the_svd_procrustes_for_s_2():
    rng = np.random.default_rng(0)
    W, Dh = rng.normal(size=(50, 4, 2)), rng.normal(size=(50, 2, 4))
    U, _, Vt = np.linalg.svd(Dh @ W)
    np.testing.assert_allclose(aligned_to(W, Dh), W @ np.swapaxes(Vt, -1, -2)
                               @ np.swapaxes(U, -1, -2), atol=1e-12)


@pytest.mark.parametrize("axes", [(0, 1, 2), (1, 3, 0), (0, 1, 2, 3)])
def test_duffy_rule_in_d_axes_integrates_smooth_functions(axes):
    box = Box((0.0, -1.0, 0.5, 0.2), (1.5, 2.0, 3.0, 0.7))
    def f(x):
        return x[:, 0] ** 2 * x[:, 1] * np.exp(x[:, 2]) * np.cos(x[:, 3])

    exact = 1.5**3 / 3 * 1.5 * (np.exp(3) - np.exp(0.5)) * (np.sin(0.7) - np.sin(0.2))
    for corner in itertools.product((False, True), repeat=len(axes)):
        nodes, weights = quadrature.duffy(box, 10, axes, corner)
        assert len(nodes) == len(axes) * 10**4
        assert weights.sum() == pytest.approx(box.volume, rel=1e-12)
        assert np.all((nodes > np.array(box.lo)) & (nodes < np.array(box.hi)))
        assert weights @ f(nodes) == pytest.approx(exact, rel=1e-10)


def test_the_4r_singular_line_is_found():
    """J of the planar 4R is singular where q2 = q3 = q4 = 0 (all links aligned), whatever q1."""
    assert ritz.singular_edge(R4, Box.cube(4)) == ((1, 2, 3), (False, False, False))


def test_accelerated_alternation_reaches_the_plain_alternations_fixed_point():
    basis = make_basis("polynomial", 4, 2)
    nodes, w = quadrature.duffy(Box.cube(4), 5, (1, 2, 3))
    ing = functional.integrands(R4, nodes, orientation="invariant")
    Q, R, _ = functional.ritz_matrices(basis, ing, nodes, w)
    factor = cho_factor(Q)
    c = cho_solve(factor, R)
    for _ in range(2000):  # the plain alternation, to its fixed point
        step = cho_solve(factor, functional.ritz_rhs(basis, functional.align(basis, ing, nodes, c),
                                                     nodes, w))
        done = np.max(np.abs(step - c)) <= 1e-13 * np.max(np.abs(step))
        c = step
        if done:
            break
    fast, _ = ritz._invariant(basis, ing, nodes, w, factor, cho_solve(factor, R))
    np.testing.assert_allclose(fast @ fast.T, c @ c.T, atol=1e-10)  # the same orbit c A


def test_the_readme_4r_polynomial_fit_converges():
    report = fit(R4, "polynomial", degree=2)
    assert report.converged and report.rule == "duffy"
    assert report.map.meta["duffy_edge"] == {"axes": [1, 2, 3], "upper": [False] * 3}
    assert report.quadrature_error < 1e-6
    # against an independent rule: plain Gauss, 14 nodes per axis (converging algebraically)
    gauss = fit(R4, "polynomial", degree=2, points=14**4, rule="gauss")
    c, g = report.coefficients, gauss.coefficients
    np.testing.assert_allclose(c @ c.T, g @ g.T, atol=2e-3)
    assert report.relative_error == pytest.approx(gauss.relative_error, abs=1e-4)


def test_fit_progress_bar_on_a_terminal_only(capsys, monkeypatch):
    import sys

    from ikgym.benchmarks.cli import main

    assert main(["fit", "--robot", "puma560", "--points", "1024"]) == 0
    assert capsys.readouterr().err == ""  # not a terminal: no bar
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert main(["fit", "--robot", "puma560", "--points", "1024"]) == 0
    assert "Ritz fit" in capsys.readouterr().err
    assert main(["fit", "--robot", "puma560", "--points", "1024", "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_the_face_search_is_bounded_for_long_arms(monkeypatch):
    """A 12-link arm with rule="duffy": faces of at most MAX_FACE joints are probed (the
    q2 = ... = q12 = 0 line has 11), so the search ends with a clear refusal after
    C(12, 2) 4 + C(12, 3) 8 = 2024 probes, not ~3^12."""
    arm = PlanarArm(np.ones(12), np.ones(12))
    calls = []
    jacobian = arm.jacobian
    monkeypatch.setattr(arm, "jacobian", lambda q: calls.append(1) or jacobian(q))
    assert ritz.singular_edge(arm, Box.cube(12)) is None
    assert len(calls) == 2024
    with pytest.raises(ValueError, match="none here"):
        fit(arm, rule="duffy", points=2**12)
