"""Tests of the Ritz fit (paper Section 4.2): bases, quadrature, the functional (14)/(21), the
fitted augmenting map, the fit report, and the paper's numbers eq. (22) and eq. (24).

The key independent check of the assembly is :func:`test_eq21_equals_direct_quadrature_of_eq13`:
E(c) from Q, R, D of eq. (21) equals a direct quadrature of ||E1^{-1} E2 - I||_F^2 m(q) (eq. (13))
with E1, E2 built from the inverses of ``ikgym.inverses``, not from the fitting code.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from math import comb

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from ikgym.fitting import (
    SCHEMA,
    AugmentingMap,
    Box,
    FitReport,
    Fourier,
    IllConditionedError,
    Linear,
    Polynomial,
    approximation_error,
    fit,
    from_spec,
    gauss_legendre,
    integrands,
    make_basis,
    ritz_matrices,
    sobol,
)
from ikgym.fitting.quadrature import duffy as duffy_rule
from ikgym.inverses import (
    dynamically_consistent_inverse,
    extended_jacobian,
    extended_jacobian_inverse,
    null_space_basis,
)

from conftest import PUMA, R3, R4, central_difference

HALF_PI = np.pi / 2

EQ22 = (0.485, -0.064, 0.107)  # paper, 3R, linear basis, (0, pi/2)^3
#: snapshots of our own converged output (regression tests only, not independent checks)
EQ22_CONVERGED = (0.48541, -0.06392, 0.10699)  # measured: converged Duffy and Gauss rules
EQ24 = (-0.0274, -0.1862, 0.04414, 0.0)  # paper, PUMA 560, linear basis, (0, pi/2)^4
PUMA_CONTINUOUS = (-0.00579, -0.06396, -0.02788, 0.0)  # measured, orientation="continuous"


def configurations(n: int, lo: float = -2.0, hi: float = 2.0):
    return hnp.arrays(float, (n,), elements=st.floats(lo, hi, allow_nan=False))


def ritz_at(robot, basis, nodes, weights, orientation="echelon"):
    ing = integrands(robot, nodes, orientation=orientation)
    return ritz_matrices(basis, ing, nodes, weights)


# -- bases -----------------------------------------------------------------------------------------

BASES = [
    Linear(3), Linear(4), Polynomial(3, 1), Polynomial(3, 2), Polynomial(3, 3), Polynomial(4, 2),
    Fourier(3, 1), Fourier(3, 2), Fourier(4, 1), Fourier(3, 2, linear=False),
]


@pytest.mark.parametrize("basis", BASES, ids=repr)
@given(data=st.data())
def test_basis_jacobian_matches_finite_differences(basis, data):
    q = data.draw(configurations(basis.n))
    fd = central_difference(basis.values, q)
    assert basis.jacobian(q).shape == (basis.p, basis.n)
    np.testing.assert_allclose(basis.jacobian(q), fd, atol=1e-6 * (1 + np.abs(fd).max()))


@pytest.mark.parametrize("basis", BASES, ids=repr)
def test_basis_is_batched(basis):
    q = np.random.default_rng(0).uniform(-1, 1, (5, 2, basis.n))
    V, D = basis.values(q), basis.jacobian(q)
    assert V.shape == (5, 2, basis.p) and D.shape == (5, 2, basis.p, basis.n)
    np.testing.assert_allclose(V[3, 1], basis.values(q[3, 1]))
    np.testing.assert_allclose(D[3, 1], basis.jacobian(q[3, 1]))


@pytest.mark.parametrize("n", [2, 3, 4, 6])
@pytest.mark.parametrize("k", [1, 2, 3])
def test_basis_function_counts(n, k):
    assert Linear(n).p == n
    # monomials of total degree 1..k in n variables (the constant drops out of Dh)
    assert Polynomial(n, k).p == comb(n + k, k) - 1
    assert Fourier(n, k).p == n * (2 * k + 1)
    assert Fourier(n, k, linear=False).p == n * 2 * k
    for b in (Linear(n), Polynomial(n, k), Fourier(n, k), Fourier(n, k, linear=False)):
        assert b.values(np.zeros(n)).shape == (b.p,)


@pytest.mark.parametrize("basis", BASES, ids=repr)
def test_basis_spec_round_trip(basis):
    spec = json.loads(json.dumps(basis.spec()))  # JSON-able
    assert from_spec(spec) == basis
    assert spec == basis.spec()  # from_spec does not consume its argument


def test_make_basis_by_name():
    assert make_basis("linear", 3) == Linear(3)
    assert make_basis("polynomial", 3, degree=3) == Polynomial(3, 3)
    assert make_basis("fourier", 4, degree=2) == Fourier(4, 2)


def test_polynomial_degree_one_is_the_linear_basis():
    P = Polynomial(3, 1)
    perm = P.exponents  # a permutation matrix: each monomial is one q_j
    assert sorted(perm.sum(axis=1).tolist()) == [1, 1, 1] and (perm.sum(axis=0) == 1).all()
    q = np.random.default_rng(1).uniform(-1, 1, (7, 3))
    np.testing.assert_allclose(P.values(q), q @ perm.T)
    lin = fit(R3, Linear(3), points=6**3, rule="gauss")
    poly = fit(R3, P, points=6**3, rule="gauss")
    assert poly.error == pytest.approx(lin.error, rel=1e-10)
    np.testing.assert_allclose(poly.map.h(q), lin.map.h(q), atol=1e-10)


@pytest.mark.parametrize("chain", [
    [Linear(3), Polynomial(3, 2), Polynomial(3, 3)],
    [Linear(3), Fourier(3, 1), Fourier(3, 2)],
], ids=["polynomial", "fourier"])
def test_nested_bases_never_fit_worse(chain):
    # same rule for all: the spans are nested, so the minimum of (21) cannot increase
    errors = [fit(R3, b, points=10**3, rule="gauss").relative_error for b in chain]
    assert all(a >= b - 1e-12 for a, b in zip(errors[:-1], errors[1:], strict=True)), errors
    assert errors[0] > errors[-1] + 1e-3  # and the richer basis does help on the 3R


# -- quadrature ------------------------------------------------------------------------------------

@st.composite
def boxes(draw, n_max: int = 4):
    n = draw(st.integers(1, n_max))
    lo = draw(hnp.arrays(float, (n,), elements=st.floats(-3, 3)))
    width = draw(hnp.arrays(float, (n,), elements=st.floats(0.1, 3)))
    return Box(tuple(lo), tuple(lo + width))


@given(box=boxes(), per_axis=st.integers(1, 6))
def test_gauss_weights_sum_to_volume_and_nodes_lie_inside(box, per_axis):
    nodes, weights = gauss_legendre(box, per_axis)
    assert nodes.shape == (per_axis**box.n, box.n) and weights.shape == (per_axis**box.n,)
    assert weights.sum() == pytest.approx(box.volume, rel=1e-12)
    assert (weights > 0).all()
    assert (nodes > np.array(box.lo)).all() and (nodes < np.array(box.hi)).all()  # open box


@given(box=boxes(), points=st.integers(1, 3000), seed=st.integers(0, 100))
def test_sobol_weights_sum_to_volume(box, points, seed):
    nodes, weights = sobol(box, points, seed)
    N = len(nodes)
    assert N >= points and N & (N - 1) == 0 and N < 2 * max(points, 1)  # power of two, rounded up
    assert weights.sum() == pytest.approx(box.volume, rel=1e-12)
    assert (nodes >= np.array(box.lo)).all() and (nodes <= np.array(box.hi)).all()
    np.testing.assert_array_equal(sobol(box, points, seed)[0], nodes)  # reproducible


def monomial_integral(box: Box, a) -> float:
    lo, hi, a = np.array(box.lo), np.array(box.hi), np.asarray(a)
    return float(np.prod((hi ** (a + 1) - lo ** (a + 1)) / (a + 1)))


@given(box=boxes(3), per_axis=st.integers(1, 5), data=st.data())
def test_gauss_integrates_polynomials_exactly(box, per_axis, data):
    # k nodes per axis: exact up to degree 2k - 1 in each variable
    a = data.draw(hnp.arrays(int, (box.n,), elements=st.integers(0, 2 * per_axis - 1)))
    nodes, weights = gauss_legendre(box, per_axis)
    exact = monomial_integral(box, a)
    approx = weights @ np.prod(nodes**a, axis=-1)
    size = (1 + np.abs([box.lo, box.hi]).max()) ** a.sum() * box.volume  # scale of the terms
    assert approx == pytest.approx(exact, rel=1e-9, abs=1e-12 * size)


def test_sobol_integrates_a_polynomial_approximately():
    box = Box((0.0, -1.0, 0.5), (HALF_PI, 1.0, 2.0))
    f = lambda q: q[:, 0] * q[:, 1] ** 2 + q[:, 2] ** 3  # noqa: E731
    exact = monomial_integral(box, (1, 2, 0)) + monomial_integral(box, (0, 0, 3))
    nodes, weights = sobol(box, 2**12)
    assert weights @ f(nodes) == pytest.approx(exact, rel=1e-3)


def test_bad_rules():
    box = Box.cube(3)
    with pytest.raises(ValueError, match="unknown quadrature rule 'simpson'"):
        fit(R3, rule="simpson", points=100)
    with pytest.raises(ValueError, match="per_axis"):
        gauss_legendre(box, 0)
    with pytest.raises(ValueError, match="points"):
        sobol(box, 0)


# -- the functional (14) and its Ritz form (21) ----------------------------------------------------

FUNCTIONAL_CASES = {
    "3R-linear": (R3, Linear(3), "echelon", 6),
    "3R-polynomial2": (R3, Polynomial(3, 2), "echelon", 6),
    "3R-fourier1-continuous": (R3, Fourier(3, 1), "continuous", 6),
    "4R-linear-s2": (R4, Linear(4), "continuous", 4),
    "puma-linear": (PUMA, Linear(4), "echelon", 4),
}


def direct_eq13(robot, basis, c, nodes, weights, orientation):
    """sum_k w_k ||E1^{-1}(q_k) E2(q_k) - I_n||_F^2 m(q_k), from the inverses (eqs. (9), (10))."""
    J, M = robot.jacobian(nodes), robot.inertia(nodes)
    m, n = J.shape[-2:]
    Dh = np.einsum("ps,kpn->ksn", c, basis.jacobian(nodes))
    E1_inv = extended_jacobian(J, Dh)  # E1 = [J; Dh]^{-1} = [J^E#, .], eq. (9)
    J_e = extended_jacobian_inverse(J, Dh)
    scale = (1 + np.abs(E1_inv).max()) * (1 + np.abs(J_e).max())
    np.testing.assert_allclose(E1_inv @ J_e, np.broadcast_to(np.eye(n)[:, :m], J_e.shape),
                               atol=1e-12 * scale)
    W = null_space_basis(J, M, orientation=orientation)
    E2 = np.concatenate([dynamically_consistent_inverse(J, M), W], axis=-1)  # eq. (10)
    K = M @ W
    np.testing.assert_allclose(np.concatenate([J, np.swapaxes(K, -1, -2)], -2) @ E2,
                               np.broadcast_to(np.eye(n), E2.shape), atol=1e-9)
    volume = np.linalg.det(J @ np.linalg.inv(M) @ np.swapaxes(J, -1, -2))  # m(q)
    frob = np.sum((E1_inv @ E2 - np.eye(n)) ** 2, axis=(-2, -1))
    return float(np.sum(weights * frob * volume))


@pytest.mark.parametrize("case", FUNCTIONAL_CASES, ids=str)
@given(seed=st.integers(0, 2**32 - 1), scale=st.sampled_from([0.1, 1.0, 3.0]))
def test_eq21_equals_direct_quadrature_of_eq13(case, seed, scale):
    robot, basis, orientation, per_axis = FUNCTIONAL_CASES[case]
    nodes, weights = gauss_legendre(Box.cube(robot.n), per_axis)
    Q, R, D = ritz_at(robot, basis, nodes, weights, orientation)
    c = scale * np.random.default_rng(seed).standard_normal((basis.p, robot.s))
    direct = direct_eq13(robot, basis, c, nodes, weights, orientation)
    assert approximation_error(c, Q, R, D) == pytest.approx(direct, rel=1e-9)


@pytest.mark.parametrize("case", FUNCTIONAL_CASES, ids=str)
def test_ritz_matrices_shapes_and_structure(case):
    robot, basis, orientation, per_axis = FUNCTIONAL_CASES[case]
    nodes, weights = gauss_legendre(Box.cube(robot.n), per_axis)
    Q, R, D = ritz_at(robot, basis, nodes, weights, orientation)
    s = robot.s
    assert Q.shape == (basis.p, basis.p) and R.shape == (basis.p, s) and D.shape == (s, s)
    np.testing.assert_array_equal(Q, Q.T)
    assert np.linalg.eigvalsh(Q)[0] > 0
    # D = int m(q) I_s dq
    J, M = robot.jacobian(nodes), robot.inertia(nodes)
    m_q = np.linalg.det(J @ np.linalg.solve(M, np.swapaxes(J, -1, -2)))
    np.testing.assert_allclose(D, weights @ m_q * np.eye(s), rtol=1e-12)
    # E(0) = tr D: Dh = 0 is "no better than nothing"
    assert approximation_error(np.zeros((basis.p, s)), Q, R, D) == pytest.approx(np.trace(D))


@pytest.mark.parametrize("case", ["3R-linear", "3R-polynomial2", "4R-linear-s2"])
def test_gradient_vanishes_at_the_fitted_coefficients(case):
    robot, basis, orientation, per_axis = FUNCTIONAL_CASES[case]
    report = fit(robot, basis, points=per_axis**robot.n, rule="gauss", orientation=orientation)
    nodes, weights = gauss_legendre(Box.cube(robot.n), per_axis)  # the fit's final rule
    Q, R, D = ritz_at(robot, basis, nodes, weights, orientation)
    c = report.coefficients
    gradient = 2 * Q @ c - 2 * R
    assert np.abs(gradient).max() <= 1e-10 * np.abs(R).max()
    assert report.error == pytest.approx(approximation_error(c, Q, R, D), rel=1e-10)
    assert report.relative_error == pytest.approx(report.error / np.trace(D), rel=1e-12)


@pytest.fixture(scope="module")
def fitted_3r_polynomial():
    report = fit(R3, Polynomial(3, 2), points=6**3, rule="gauss")
    nodes, weights = gauss_legendre(Box.cube(3), 6)
    return report, ritz_at(R3, report.map.basis, nodes, weights)


@given(d=hnp.arrays(float, (9, 1), elements=st.floats(-1, 1)))
def test_fitted_coefficients_minimise_eq21(fitted_3r_polynomial, d):
    report, (Q, R, D) = fitted_3r_polynomial
    c = report.coefficients
    best, perturbed = approximation_error(c, Q, R, D), approximation_error(c + d, Q, R, D)
    assert perturbed >= best - 1e-12
    # E(c* + d) = E(c*) + d^T Q d exactly (the cross term is the gradient, zero at c*)
    assert perturbed == pytest.approx(best + (d.T @ Q @ d).item(), rel=1e-9, abs=1e-12)


def test_relative_error_of_the_3r_lies_strictly_between_0_and_1():
    report = fit(R3, points=8**3, rule="gauss")
    assert 0 < report.relative_error < 1
    assert report.error > 0


# -- the paper's numbers ---------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs", [{"points": 16**3}, {"tol": 1e-4}], ids=["16^3", "tol=1e-4"])
def test_eq22_reproduced_to_the_printed_decimals(kwargs):
    report = fit(R3, **kwargs)
    c = report.coefficients[:, 0]
    assert report.rule == "duffy"  # "auto": J is singular on the box edge q2 = q3 = 0
    assert report.map.meta["duffy_edge"] == {"axes": [1, 2], "upper": [False, False]}
    assert tuple(np.round(c, 3)) == EQ22


@pytest.mark.regression
def test_eq22_converged_value():
    """Snapshot, not an independent check: today's converged 3R coefficients (the independent
    ones are the paper's digits, above, and Duffy against plain Gauss, below)."""
    report = fit(R3, tol=1e-5)
    np.testing.assert_allclose(report.coefficients[:, 0], EQ22_CONVERGED, atol=3e-5)
    assert report.quadrature_error < 1e-5


def test_duffy_and_plain_gauss_agree_where_both_converge():
    """Independent rules, same integral: the Duffy rule at 12 per axis (3456 nodes) against plain
    Gauss at 40 per axis (64000 nodes, converging only algebraically)."""
    duffy = fit(R3, points=2 * 12**3, rule="duffy").coefficients[:, 0]
    gauss = fit(R3, points=40**3, rule="gauss").coefficients[:, 0]
    np.testing.assert_allclose(duffy, gauss, atol=1e-5)


def test_duffy_rule_integrates_smooth_functions_and_sums_to_the_volume():
    box = Box((0.0, -1.0, 0.5), (1.5, 2.0, 3.0))
    for corner in [(False, False), (True, False), (False, True), (True, True)]:
        nodes, weights = duffy_rule(box, 12, (1, 2), corner)
        assert weights.sum() == pytest.approx(box.volume)
        assert np.all((nodes > np.array(box.lo)) & (nodes < np.array(box.hi)))
        value = weights @ (nodes[:, 0] ** 2 * nodes[:, 1] * np.exp(nodes[:, 2]))
        assert value == pytest.approx(1.5**3 / 3 * 1.5 * (np.exp(3) - np.exp(0.5)), rel=1e-12)


def test_duffy_without_a_singular_edge_is_refused():
    with pytest.raises(ValueError, match="no edge|none here"):
        fit(R3, region=Box((0.2, 0.2, 0.2), (1.5, 1.5, 1.5)), rule="duffy", points=500)


@pytest.fixture(scope="module")
def puma_echelon():
    return fit(PUMA, points=2**16, rule="sobol")


def test_eq24_reproduced_with_echelon_orientation(puma_echelon):
    c = puma_echelon.coefficients[:, 0]
    assert puma_echelon.points == 2**16
    assert puma_echelon.map.meta["orientation"] == "echelon"
    np.testing.assert_allclose(c, EQ24, atol=2e-4)
    assert abs(c[3]) < 1e-12  # q4 (the wrist roll) decouples: its coefficient is zero


def test_auto_rule_picks_sobol_for_the_puma_duffy_for_the_3r_and_gauss_elsewhere():
    # the echelon W of the PUMA flips sign inside the box, so the integrand jumps
    assert fit(PUMA, points=2**10).rule == "sobol"
    assert fit(PUMA, points=2**10, orientation="continuous").rule == "gauss"
    # the 3R's J is singular on the box edge q2 = q3 = 0; a box away from it is smooth
    assert fit(R3, points=2**9).rule == "duffy"
    assert fit(R3, region=Box((0.2, 0.2, 0.2), (1.5, 1.5, 1.5)), points=2**9).rule == "gauss"


def test_continuous_orientation_does_not_give_eq24():
    """The functional (14) depends on the sign convention of W; only the echelon one (the paper's,
    pointwise "last component positive") reproduces eq. (24). Documented finding."""
    report = fit(PUMA, points=2**14, rule="sobol", orientation="continuous")
    c = report.coefficients[:, 0]
    assert abs(c[3]) < 1e-12
    assert np.abs(c - EQ24).max() > 0.1


@pytest.mark.regression
def test_continuous_orientation_value():
    """Snapshot, not an independent check: today's PUMA coefficients with the continuous W
    (the README's second PUMA row)."""
    report = fit(PUMA, points=2**14, rule="sobol", orientation="continuous")
    np.testing.assert_allclose(report.coefficients[:, 0], PUMA_CONTINUOUS, atol=1e-4)


# -- s = 2: the 4-link planar arm ------------------------------------------------------------------

@pytest.fixture(scope="module")
def fitted_4r():
    return fit(R4, points=6**4, rule="gauss")


def test_s2_fit_shapes(fitted_4r):
    amap = fitted_4r.map
    assert fitted_4r.coefficients.shape == (4, 2) and amap.s == 2 and amap.n == 4
    assert amap.meta["orientation"] == "invariant"
    q = np.random.default_rng(2).uniform(0, HALF_PI, (5, 3, 4))
    assert amap.h(q).shape == (5, 3, 2) and amap.Dh(q).shape == (5, 3, 2, 4)
    assert amap.Dh(q[0, 0]).shape == (2, 4)
    assert np.all(np.isfinite(fitted_4r.coefficients))
    coefficients = fitted_4r.to_dict()["coefficients"]
    assert isinstance(coefficients, list) and all(
        isinstance(row, list) and len(row) == 2 for row in coefficients)
    assert len(coefficients) == 4


@given(q=configurations(4, 0.05, HALF_PI - 0.05))
def test_s2_fitted_extended_inverse_is_a_right_inverse(fitted_4r, q):
    amap = fitted_4r.map
    J = R4.jacobian(q)
    J_e = amap.inverse(J, q)
    assert J_e.shape == (4, 2)
    np.testing.assert_allclose(J @ J_e, np.eye(2), atol=1e-9)
    np.testing.assert_allclose(amap.Dh(q) @ J_e, np.zeros((2, 2)), atol=1e-9)


# -- AugmentingMap ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def fourier_map():
    c = np.random.default_rng(3).standard_normal((Fourier(3, 2).p, 2))
    return AugmentingMap(Fourier(3, 2), c, {"robot": "test", "note": [1, 2]})


def test_map_save_load_round_trip(tmp_path, fourier_map):
    path = fourier_map.save(tmp_path / "map.json")
    data = json.loads(path.read_text())
    assert data["schema"] == SCHEMA
    loaded = AugmentingMap.load(path)
    assert loaded.basis == fourier_map.basis and loaded.meta == fourier_map.meta
    np.testing.assert_array_equal(loaded.coefficients, fourier_map.coefficients)
    q = np.random.default_rng(4).uniform(-1, 1, (6, 3))
    np.testing.assert_array_equal(loaded.h(q), fourier_map.h(q))
    assert [p.name for p in tmp_path.iterdir()] == ["map.json"]  # no temporary file left behind


def test_fitted_map_round_trip_keeps_provenance(tmp_path):
    report = fit(R3, points=5**3, rule="gauss")
    loaded = AugmentingMap.load(report.map.save(tmp_path / "3r.json"))
    np.testing.assert_array_equal(loaded.coefficients, report.coefficients)
    assert loaded.meta["region"] == Box.cube(3).to_dict()
    assert loaded.meta["orientation"] == "echelon"


@pytest.mark.parametrize("schema", ["ikgym.augmenting_map/0", None, "something else"])
def test_map_load_rejects_a_wrong_schema(tmp_path, fourier_map, schema):
    data = fourier_map.to_dict()
    if schema is None:
        del data["schema"]
    else:
        data["schema"] = schema
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="schema"):
        AugmentingMap.load(path)


@pytest.mark.parametrize("basis,s", [(Linear(3), 1), (Polynomial(3, 3), 1), (Fourier(3, 2), 2),
                                     (Polynomial(4, 2), 2)], ids=repr)
@given(data=st.data())
def test_map_h_and_Dh_agree_by_finite_differences(basis, s, data):
    c = data.draw(hnp.arrays(float, (basis.p, s), elements=st.floats(-1, 1)))
    q = data.draw(configurations(basis.n, -1.5, 1.5))
    amap = AugmentingMap(basis, c)
    fd = central_difference(amap.h, q)
    np.testing.assert_allclose(amap.Dh(q), fd, atol=1e-6 * (1 + np.abs(fd).max()))


def test_map_coefficient_validation():
    flat = AugmentingMap(Linear(3), [1.0, 2.0, 3.0])
    assert flat.coefficients.shape == (3, 1) and flat.s == 1
    with pytest.raises(ValueError):
        flat.coefficients[0, 0] = 5.0  # frozen value: read-only array
    with pytest.raises(ValueError, match=r"shape \(3, s\)"):
        AugmentingMap(Linear(3), np.zeros((4, 1)))
    with pytest.raises(ValueError, match="finite"):
        AugmentingMap(Linear(3), [0.0, np.nan, 0.0])


# -- bases the library does not know ---------------------------------------------------------------

@dataclass(frozen=True)
class Duplicated:
    """q1, q2, q3 and q1 again: two identical basis functions, so Q is singular."""

    n: int = 3
    p: int = 4

    def values(self, q):
        q = np.asarray(q, dtype=float)
        return np.concatenate([q, q[..., :1]], axis=-1)

    def jacobian(self, q):
        D = Linear(3).jacobian(q)
        return np.concatenate([D, D[..., :1, :]], axis=-2)


@dataclass(frozen=True)
class Cubes:
    """q_j^3, a custom well-posed basis without spec()."""

    n: int = 3
    p: int = 3

    def values(self, q):
        return np.asarray(q, dtype=float) ** 3

    def jacobian(self, q):
        q = np.asarray(q, dtype=float)
        return (3 * q**2)[..., None] * np.eye(3)


def test_custom_basis_fits_but_cannot_be_saved(tmp_path):
    report = fit(R3, Cubes(), points=6**3, rule="gauss")
    assert np.all(np.isfinite(report.coefficients))
    assert report.to_dict()["basis"] is None
    with pytest.raises(ValueError, match="spec"):
        report.map.save(tmp_path / "cubes.json")


@pytest.mark.parametrize("basis,region", [
    (Duplicated(), None),
    (Fourier(3, 2), Box.cube(3, 0.0, 1e-3)),  # sin k q ~ k q on a tiny box: dependent
], ids=["duplicated", "fourier-tiny-region"])
def test_ill_conditioned_Q_raises(basis, region):
    with pytest.raises(IllConditionedError, match="condition number") as info:
        fit(R3, basis, region, points=8**3, rule="gauss")
    assert "smaller basis" in str(info.value)
    assert info.value.condition > 1e12 and info.value.p == basis.p
    assert isinstance(info.value, np.linalg.LinAlgError)


# -- near-singular nodes ---------------------------------------------------------------------------

def test_near_singular_nodes_are_dropped_and_counted():
    # the region holds the stretched arm q2 = q3 = 0; with 7 Gauss nodes per axis (odd), the middle
    # node is 0, so the 7 nodes (q1, 0, 0) are singular
    region = Box((0.0, -0.1, -0.1), (1.5, 0.1, 0.1))
    report = fit(R3, region=region, points=7**3, rule="gauss")
    assert report.points == 7**3
    assert report.near_singular == 7
    assert np.all(np.isfinite(report.coefficients)) and np.isfinite(report.error)
    assert report.to_dict()["near_singular"] == 7
    # an even count misses the singular line
    assert fit(R3, region=region, points=6**3, rule="gauss").near_singular == 0


# -- the report ------------------------------------------------------------------------------------

def test_report_to_dict_and_summary():
    report = fit(R3, tol=1e-4)
    assert isinstance(report, FitReport)
    d = report.to_dict()
    assert {"coefficients", "error", "relative_error", "points", "seconds"} <= d.keys()
    # one shape whatever s: the (p, s) nested list (here s = 1)
    assert isinstance(d["coefficients"], list) and len(d["coefficients"]) == 3
    assert all(isinstance(row, list) and len(row) == 1 and isinstance(row[0], float)
               for row in d["coefficients"])
    assert d["points"] == report.points and d["seconds"] > 0
    assert json.loads(json.dumps(d)) == d
    # converged: the change against the previous, coarser rule is below tol
    assert 0 <= report.quadrature_error < 1e-4
    assert report.condition >= 1
    text = report.summary()
    assert "h1(q)" in text and "E(c*)" in text and f"{report.coefficients[0, 0]:+.5f}" in text


def test_fit_with_points_estimates_quadrature_error_against_a_coarser_rule():
    report = fit(R3, points=10**3, rule="gauss")
    assert report.points == 10**3
    assert 0 < report.quadrature_error < 1e-3


# -- bad input -------------------------------------------------------------------------------------

@pytest.mark.parametrize("lo,hi,message", [
    ((0, 0, 0), (1, 0, 1), "empty or inverted on joint 2"),
    ((0, 1, 0), (1, 0.5, 1), "empty or inverted on joint 2"),
    ((0, np.nan, 0), (1, 1, 1), "finite"),
    ((0, 0, 0), (1, np.inf, 1), "finite"),
    ((), (), "non-empty"),
    ((0, 0), (1, 1, 1), "equal length"),
])
def test_bad_regions(lo, hi, message):
    with pytest.raises(ValueError, match=message):
        Box(lo, hi)


def test_region_parse():
    assert Box.parse("0:pi/2,0:pi/2,0:pi/2") == Box.cube(3)
    assert Box.parse("-1:2, 0.5:pi") == Box((-1.0, 0.5), (2.0, np.pi))
    with pytest.raises(ValueError, match="inverted on joint 2"):
        Box.parse("0:pi/2,1:0")
    for text in ("0-1", "a:b", "0:1:2", "", "0:pi/2,,0:1"):
        with pytest.raises(ValueError, match="lo:hi per joint"):
            Box.parse(text)


@pytest.mark.parametrize("kwargs,message", [
    ({"basis": "spline"}, "unknown basis 'spline'; choose one of linear, polynomial, fourier"),
    ({"basis": "polynomial", "degree": 0}, "degree must be an integer >= 1"),
    ({"basis": "fourier", "degree": 0}, "order must be an integer >= 1"),
    ({"basis": "polynomial", "degree": 3, "points": 8}, "too few quadrature points"),
    ({"basis": "polynomial", "degree": 3, "points": 8, "rule": "sobol"},
     "too few quadrature points"),
    ({"region": Box.cube(4)}, "region has 4 joints but the robot has n = 3"),
    ({"basis": Linear(4)}, "basis is for n = 4 joints"),
    ({"rule": "simpson"}, "unknown quadrature rule 'simpson'"),
    ({"points": 0}, "points must be a positive integer"),
    ({"points": 2.5}, "points must be a positive integer"),
    ({"tol": 0.0}, "tol must be positive"),
    ({"tol": float("nan")}, "tol must be positive"),
    ({"orientation": "sideways", "points": 64}, "unknown orientation"),
])
def test_bad_fit_input(kwargs, message):
    with pytest.raises(ValueError, match=message):
        fit(R3, **kwargs)


def test_echelon_orientation_needs_s_equal_1():
    with pytest.raises(ValueError, match="s = 1"):
        fit(R4, points=3**4, rule="gauss", orientation="echelon")


def test_bad_basis_specs():
    with pytest.raises(ValueError, match="unknown basis 'spline' in spec"):
        from_spec({"name": "spline", "n": 3})
    with pytest.raises(ValueError, match="n must be an integer >= 1"):
        Linear(0)
    with pytest.raises(ValueError, match="degree"):
        Polynomial(3, True)
