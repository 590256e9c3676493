"""The Ritz fit beyond the paper: the frame-free functional for s > 1, any weighted inverse,
the fit of URDF arms (joint-limit regions, Sobol in 7-D), and the errors of bad input."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import cho_factor, cho_solve

from ikgym.fitting import Box, Linear, fit, functional, quadrature, ritz
from ikgym.inverses import DCFrame, dynamically_consistent_frame, pseudo_inverse
from ikgym.robots import PlanarArm, planar3r

R4 = PlanarArm((1.0, 0.8, 0.6, 0.4), (1.0, 0.8, 0.6, 0.4))


def invariant_fit(ing, basis, nodes, w):
    Q, R, D = functional.ritz_matrices(basis, ing, nodes, w)
    factor = cho_factor(Q)
    c, R = ritz._invariant(basis, ing, nodes, w, factor, cho_solve(factor, R))
    return c, functional.approximation_error(c, Q, R, D)


def test_the_invariant_functional_does_not_depend_on_the_choice_of_w():
    """W -> W A(q), A(q) random orthogonal at every node: the same J^E# (c c^T) and E*."""
    basis, box = Linear(4), Box.cube(4)
    nodes, w = quadrature.sobol(box, 1024)
    ing = functional.integrands(R4, nodes, orientation="invariant")
    A = np.linalg.qr(np.random.default_rng(0).normal(size=(len(ing.W), 2, 2)))[0]
    c1, e1 = invariant_fit(ing, basis, nodes, w)
    c2, e2 = invariant_fit(replace(ing, W=ing.W @ A), basis, nodes, w)
    np.testing.assert_allclose(c1 @ c1.T, c2 @ c2.T, atol=1e-10)
    assert e1 == pytest.approx(e2, rel=1e-10)
    Q, R, D = functional.ritz_matrices(basis, ing, nodes, w)  # the pointwise (Procrustes) W
    assert e1 < functional.approximation_error(cho_solve(cho_factor(Q), R), Q, R, D)
    q = nodes[:50]
    Jbar = [np.concatenate([R4.jacobian(q), np.broadcast_to(c.T, (50, 2, 4))], -2)
            for c in (c1, c2)]
    np.testing.assert_allclose(*(np.linalg.inv(J)[..., :2] for J in Jbar), atol=1e-9)


def test_s2_default_fit_is_invariant_and_gauge_fixed():
    coarse, fine = fit(R4, points=2**11, rule="sobol"), fit(R4, points=2**13, rule="sobol")
    assert fine.map.meta["orientation"] == "invariant"
    c = fine.coefficients
    np.testing.assert_allclose(coarse.coefficients, c, atol=0.02)  # same orbit member
    QcQ = c.T @ functional.ritz_matrices(
        Linear(4), functional.integrands(R4, *quadrature.sobol(Box.cube(4), 2**13)[:1],
                                         orientation="invariant"),
        *quadrature.sobol(Box.cube(4), 2**13))[0] @ c
    assert abs(QcQ[0, 1]) < 1e-8 * abs(QcQ).max() and QcQ[0, 0] >= QcQ[1, 1]


def test_s1_invariant_equals_continuous_without_extended_singularity():
    robot = planar3r()
    a = fit(robot, points=6**3, rule="gauss", orientation="continuous")
    b = fit(robot, points=6**3, rule="gauss", orientation="invariant")
    np.testing.assert_allclose(abs(b.coefficients), abs(a.coefficients), atol=1e-12)
    assert b.error == pytest.approx(a.error, rel=1e-12)


def test_weights_one_code_path():
    robot = planar3r()
    dc = fit(robot, points=8**3, rule="gauss")
    same = fit(robot, points=8**3, rule="gauss", weight=lambda q: robot.inertia(q))
    np.testing.assert_allclose(same.coefficients, dc.coefficients, atol=1e-13)
    pinv = fit(robot, points=8**3, rule="gauss", weight="identity")
    assert pinv.map.meta["weight"] == "identity"
    q = np.random.default_rng(1).uniform(0.1, np.pi / 2 - 0.1, (200, 3))
    J, P = robot.jacobian(q), pseudo_inverse(robot.jacobian(q))
    gap = {name: np.median(np.linalg.norm(f.map.inverse(J, q) - P, axis=(-2, -1)))
           for name, f in (("dc", dc), ("pinv", pinv))}
    assert gap["pinv"] < 0.3 * gap["dc"]  # the identity weight's EJ approximates pinv


def test_dynamically_consistent_frame_returns_one_named_tuple():
    robot = planar3r()
    q = np.array([[0.3, 0.7, 0.9]])
    J, M = robot.jacobian(q), robot.inertia(q)
    f = dynamically_consistent_frame(J, M, with_volume=True)
    assert isinstance(f, DCFrame) and f.J_dc.shape == (1, 3, 2) and f.W.shape == (1, 3, 1)
    np.testing.assert_allclose(f.volume, np.linalg.det(J @ np.linalg.solve(M, np.swapaxes(J, -1,
                                                                                          -2))))
    g = dynamically_consistent_frame(J, M, with_inverse=False)
    assert g.J_dc is None and g.volume is None
    np.testing.assert_allclose(g.W, f.W)


def test_bad_input():
    robot = planar3r()
    with pytest.raises(ValueError, match="unknown weight 'kinetic'.*callable G"):
        fit(robot, points=64, weight="kinetic")
    with pytest.raises(ValueError, match=r"weight\(q\) must return shape"):
        fit(robot, points=64, rule="sobol", weight=lambda q: np.eye(3))
    with pytest.raises(ValueError, match="unknown orientation 'up'"):
        fit(robot, points=64, orientation="up")
    square = PlanarArm((1.0, 1.0), (1.0, 1.0))
    with pytest.raises(ValueError, match=r"needs a redundant arm \(s = n - m >= 1\)"):
        fit(square, points=64)


def test_urdf_arm_fit_uses_sobol_and_joint_limits():
    pytest.importorskip("pinocchio")
    from ikgym.robots import panda

    arm = panda()
    ready = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
    box = Box(tuple(ready - 0.3), tuple(ready + 0.3))
    report = fit(arm, region=box, points=512)
    assert report.rule == "sobol" and report.coefficients.shape == (7, 1)
    assert 0 < report.relative_error < 1
    assert report.quadrature_error < 0.05 * np.abs(report.coefficients).max()
    assert ritz.default_region(arm) == Box(tuple(arm.joint_limits[0]), tuple(arm.joint_limits[1]))
    wide = Box(tuple(ready - 0.3), tuple(ready + [0.3, 0.3, 0.3, 3.0, 0.3, 0.3, 0.3]))
    with pytest.raises(ValueError, match="region leaves the joint limits on joint 4"):
        fit(arm, region=wide, points=64)
