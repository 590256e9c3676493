"""Property tests of the Jacobian inverses (paper Sections 2-4) on the planar 3R, a planar 4R
(s = 2), the PUMA 560 sub-manipulator and random well-conditioned matrices.

Identities: J J# = I, Dh J^E# = 0, J^E# = J^DC# for Dh = W^T M (eqs. (9)-(10)), eq. (8) for
the DC inverse, J W = 0 and W^T M W = I_s (eqs. (15)-(16)); then batching, broadcasting, the
null-space projectors and the typed errors at singular or invalid input.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from ikgym.inverses import (
    InverseError,
    NotPositiveDefiniteError,
    SingularConfigurationError,
    damped_least_squares,
    dynamically_consistent_inverse,
    extended_jacobian,
    extended_jacobian_inverse,
    leakage,
    null_space_basis,
    pseudo_inverse,
    torque_null_space_projector,
    velocity_null_space_projector,
    weighted_pseudo_inverse,
)

from conftest import PUMA, R3, R4_TAPERED, random_matrix, random_orthogonal, random_spd

ROBOTS = {"planar3r": R3, "planar4r": R4_TAPERED, "puma560": PUMA}
PLANAR3R = ROBOTS["planar3r"]
STRETCHED_3R = np.array([0.3, 0.0, 0.0])  # all links aligned: rank J = 1
SHAPES = [(1, 2), (2, 3), (2, 4), (3, 4), (2, 5), (3, 6)]  # (m, n) of random Jacobians
EPS = 1e-9  # tolerance of identities at well-conditioned input

angle = st.floats(-np.pi, np.pi, allow_nan=False, allow_infinity=False)
seeds = st.integers(0, 2**32 - 1)
robot_names = pytest.mark.parametrize("name", list(ROBOTS))


# -- helpers -----------------------------------------------------------------------------------
def T(a):
    return np.swapaxes(a, -1, -2)


def eye_like(a):
    """Identity of the size of a's last axis, broadcast over its batch."""
    return np.broadcast_to(np.eye(a.shape[-1]), a.shape)


def sigma_ratio(A):
    sv = np.linalg.svd(A, compute_uv=False)
    return sv[..., -1] / sv[..., 0]


def spectral_norm(A):
    return np.linalg.svd(A, compute_uv=False)[..., 0]


def JMinv(J, M):
    """J M^-1 (M symmetric)."""
    return T(np.linalg.solve(M, T(J)))


@st.composite
def regular_q(draw, robot, margin=1e-2, shape=()):
    """Configurations q of shape ``shape + (n,)`` at which sigma_min / sigma_max (J) > margin."""
    q = draw(hnp.arrays(float, shape + (robot.n,), elements=angle))
    assume(np.all(sigma_ratio(robot.jacobian(q)) > margin))
    return q


@st.composite
def robot_problem(draw, name):
    """(J, M, G, Dh) at a regular configuration: G random SPD, Dh random with [J; Dh] regular."""
    robot = ROBOTS[name]
    q = draw(regular_q(robot))
    rng = np.random.default_rng(draw(seeds))
    J, M = robot.jacobian(q), robot.inertia(q)
    Dh = rng.uniform(-1, 1, (robot.s, robot.n))
    assume(sigma_ratio(np.vstack([J, Dh])) > 1e-3)
    return J, M, random_spd(rng, robot.n), Dh


@st.composite
def matrix_problem(draw):
    """(J, M, G, Dh) from random well-conditioned matrices of a random shape."""
    m, n = draw(st.sampled_from(SHAPES))
    rng = np.random.default_rng(draw(seeds))
    J = random_matrix(rng, m, n)
    Dh = random_matrix(rng, n - m, n)
    assume(sigma_ratio(np.vstack([J, Dh])) > 1e-3)
    return J, random_spd(rng, n), random_spd(rng, n), Dh


def problems(name):
    return matrix_problem() if name == "matrices" else robot_problem(name)


problem_names = pytest.mark.parametrize("name", [*ROBOTS, "matrices"])


def right_inverses(J, M, G, Dh):
    """Every right inverse the package offers, by name."""
    W = null_space_basis(J, M)
    return {
        "pinv": pseudo_inverse(J),
        "weighted": weighted_pseudo_inverse(J, G),
        "dc": dynamically_consistent_inverse(J, M),
        "extended(Dh)": extended_jacobian_inverse(J, Dh),
        "extended(W^T M)": extended_jacobian_inverse(J, T(W) @ M),
    }


# -- right inverses: J J# = I ------------------------------------------------------------------
@problem_names
@given(data=st.data())
def test_every_inverse_is_a_right_inverse(name, data):
    J, M, G, Dh = data.draw(problems(name))
    m, n = J.shape
    for label, X in right_inverses(J, M, G, Dh).items():
        assert X.shape == (n, m), label
        assert np.all(np.isfinite(X)), label
        np.testing.assert_allclose(J @ X, np.eye(m), atol=EPS, err_msg=label)


@problem_names
@given(data=st.data())
def test_pseudo_inverse_is_moore_penrose_and_weighted_ones_minimise_the_weighted_norm(name, data):
    J, M, G, _ = data.draw(problems(name))
    X = pseudo_inverse(J)
    np.testing.assert_allclose(X, np.linalg.pinv(J), atol=EPS)
    np.testing.assert_allclose(weighted_pseudo_inverse(J, np.eye(J.shape[-1])), X, atol=EPS)
    # J^DC# = M^-1/2 (J M^-1/2)^+: the M-weighted inverse through numpy's SVD pseudo-inverse
    eig, V = np.linalg.eigh(M)
    M_half_inv = (V / np.sqrt(eig)) @ V.T
    np.testing.assert_allclose(dynamically_consistent_inverse(J, M),
                               M_half_inv @ np.linalg.pinv(J @ M_half_inv), atol=1e-8)
    # closed forms G^-1 J^T (J G^-1 J^T)^-1, and G-orthogonality to ker J (minimum G-norm)
    W = null_space_basis(J, M)
    weighted = ((G, weighted_pseudo_inverse(J, G)), (M, dynamically_consistent_inverse(J, M)))
    for weight, Xw in weighted:
        GiJt = np.linalg.solve(weight, J.T)
        np.testing.assert_allclose(Xw, GiJt @ np.linalg.inv(J @ GiJt), atol=1e-8)
        np.testing.assert_allclose(Xw.T @ weight @ W, 0, atol=1e-8)


@pytest.mark.parametrize("ratio", [1e-4, 1e-6, 2e-8])
def test_right_inverses_stay_accurate_just_above_rcond(ratio):
    """Accepted input (sigma_min / sigma_max >= rcond = 1e-8) gives J J# = I to ~ eps cond(J),
    not eps cond(J)^2 as forming J J^T would (no correct digit left at 1e-8)."""
    rng = np.random.default_rng(7)
    J = random_orthogonal(rng, 2) @ np.diag([1.0, ratio]) @ random_orthogonal(rng, 4)[:2]
    M = random_spd(rng, 4)
    for X in (pseudo_inverse(J), weighted_pseudo_inverse(J, M),
              dynamically_consistent_inverse(J, M)):
        np.testing.assert_allclose(J @ X, np.eye(2), atol=1e-14 / ratio)


def test_paper_eq22_extended_inverse_is_a_right_inverse_on_the_region():
    """h(q) = 0.485 q1 - 0.064 q2 + 0.107 q3 (eq. (22)) over Q = (0, pi/2)^3."""
    Dh = np.array([[0.485, -0.064, 0.107]])
    q = np.random.default_rng(22).uniform(0.05, np.pi / 2, (200, 3))
    J = PLANAR3R.jacobian(q)
    X = extended_jacobian_inverse(J, Dh)
    np.testing.assert_allclose(J @ X, eye_like(J @ X), atol=EPS)
    np.testing.assert_allclose(Dh @ X, 0, atol=EPS)


# -- damped least squares ----------------------------------------------------------------------
@problem_names
@given(data=st.data())
def test_damped_least_squares_tends_to_the_pseudo_inverse(name, data):
    J = data.draw(problems(name))[0]
    X = pseudo_inverse(J)
    smin = np.linalg.svd(J, compute_uv=False)[-1]
    errors = []
    for lam in (1e-1, 1e-2, 1e-3, 1e-4):
        D = damped_least_squares(J, lam)
        err = spectral_norm(D - X)
        # sigma / (sigma^2 + lam^2) - 1 / sigma = -lam^2 / (sigma (sigma^2 + lam^2))
        assert err <= lam**2 / smin**3 * (1 + 1e-6) + 1e-10
        # I - J J^DLS = lam^2 (J J^T + lam^2)^-1: norm lam^2 / (smin^2 + lam^2)
        resid = spectral_norm(np.eye(J.shape[0]) - J @ D)
        np.testing.assert_allclose(resid, lam**2 / (smin**2 + lam**2), rtol=1e-6, atol=1e-12)
        errors.append(err)
    assert errors == sorted(errors, reverse=True)
    # the limit: damping far below sigma_min gives the pseudo-inverse to rounding
    D = damped_least_squares(J, 1e-6 * smin)
    assert spectral_norm(D - X) <= 1e-9 * spectral_norm(X)


def singular_jacobians():
    """Rank-deficient Jacobians: stretched/folded 3R, stretched 4R, a PUMA singularity, zero."""
    puma_q3 = np.arctan2(-0.4331, 0.0203)  # q2 = 0 and r2 = r3 = 0: J loses a rank
    return {
        "3r stretched": PLANAR3R.jacobian(STRETCHED_3R),
        "3r folded": PLANAR3R.jacobian([1.0, np.pi, 0.0]),
        "4r stretched": ROBOTS["planar4r"].jacobian([-0.7, 0.0, 0.0, 0.0]),
        "puma": ROBOTS["puma560"].jacobian([0.2, 0.0, puma_q3, 0.4]),
        "rank one": np.outer([1.0, 2.0], [0.5, -1.0, 3.0]),
        # parallel rows whose rounded det(J J^T) / tr^2 (1.06e-16) once passed the cheap test
        "parallel rows": np.outer([1.0, 1.0 + 1e-6], [0.709, -0.734, 0.034]),
        "zero": np.zeros((2, 3)),
    }


@pytest.mark.parametrize("label", list(singular_jacobians()))
@given(lam=st.floats(1e-12, 10.0))
def test_damped_least_squares_is_bounded_at_a_singular_jacobian(label, lam):
    J = singular_jacobians()[label]
    U, sv, Vh = np.linalg.svd(J, full_matrices=False)
    assert sv[-1] <= 1e-12 * max(sv[0], 1.0)
    D = damped_least_squares(J, lam)  # never raises: defined at singularities
    assert np.all(np.isfinite(D))
    # sigma / (sigma^2 + lam^2) <= 1 / (2 lam)
    assert spectral_norm(D) <= (1 + 1e-9) / (2 * lam)
    # V diag(sigma / (sigma^2 + lam^2)) U^T, to rounding relative to the bound 1 / (2 lam)
    np.testing.assert_allclose(D, Vh.T @ np.diag(sv / (sv**2 + lam**2)) @ U.T,
                               atol=1e-12 / lam)


@pytest.mark.parametrize("damping", [0.0, -0.1, np.nan, np.inf])
def test_damped_least_squares_rejects_a_bad_damping(damping):
    with pytest.raises(ValueError, match="damping"):
        damped_least_squares(PLANAR3R.jacobian([0.1, 0.2, 0.3]), damping)


# -- extended inverse: annihilation and eqs. (9)-(10) ------------------------------------------
@problem_names
@given(data=st.data())
def test_extended_inverse_annihilates_dh(name, data):
    J, M, _, Dh = data.draw(problems(name))
    X = extended_jacobian_inverse(J, Dh)
    np.testing.assert_allclose(Dh @ X, 0, atol=EPS)
    # the m first columns of the inverse of [J; Dh] (eq. (3))
    Jbar = extended_jacobian(J, Dh)
    np.testing.assert_array_equal(Jbar, np.vstack([J, Dh]))
    np.testing.assert_allclose(X, np.linalg.inv(Jbar)[:, : J.shape[0]], atol=EPS)


@problem_names
@given(data=st.data())
def test_extended_inverse_with_dh_equal_wtm_is_the_dc_inverse(name, data):
    """Eq. (10): [J; K^T]^-1 = [J^DC#, M^-1 K] with K = M W, so E_1^-1 E_2 = I in eq. (13)."""
    J, M, _, _ = data.draw(problems(name))
    W = null_space_basis(J, M)
    K = M @ W
    DC = dynamically_consistent_inverse(J, M)
    np.testing.assert_allclose(extended_jacobian_inverse(J, K.T), DC, atol=EPS)
    E1_inv = np.vstack([J, K.T])  # E_1^-1 of eq. (9) with Dh = K^T, by hand
    np.testing.assert_array_equal(extended_jacobian(J, K.T), E1_inv)
    E2 = np.hstack([DC, W])  # the right-hand side of eq. (10), from J^DC# and W
    # [J; W^T M] [J^DC#, W] = [[J J^DC#, J W], [W^T M J^DC#, W^T M W]] = I
    np.testing.assert_allclose(E1_inv @ E2, np.eye(J.shape[-1]), atol=EPS)
    np.testing.assert_allclose(np.linalg.inv(E1_inv), E2, atol=EPS)


# -- leakage, eq. (8) --------------------------------------------------------------------------
@problem_names
@given(data=st.data())
def test_dc_inverse_has_zero_leakage(name, data):
    J, M, _, _ = data.draw(problems(name))
    scale = np.sum(JMinv(J, M) ** 2)  # ||J M^-1||_F^2, leakage of J# = 0
    W = null_space_basis(J, M)
    for X in (dynamically_consistent_inverse(J, M), extended_jacobian_inverse(J, W.T @ M)):
        delta = leakage(J, M, X)
        assert delta.shape == ()
        assert 0 <= delta <= 1e-20 * scale
        # eq. (8) for an arbitrary Gamma_0
        gamma0 = np.linspace(-1.0, 2.0, J.shape[-1])
        P = torque_null_space_projector(J, X)
        np.testing.assert_allclose(JMinv(J, M) @ P @ gamma0, 0, atol=1e-10 * np.sqrt(scale))


@given(q=regular_q(PLANAR3R))
def test_pseudo_inverse_leaks_on_the_3r(q):
    """Generic 3R configurations: J^P# is not dynamically consistent. (Its leakage vanishes only
    at isolated regular points, e.g. (q2, q3) ~ (2.1361, 2.2281) for any q1.)"""
    J, M = PLANAR3R.jacobian(q), PLANAR3R.inertia(q)
    rel = leakage(J, M, pseudo_inverse(J)) / np.sum(JMinv(J, M) ** 2)
    assert rel > 1e-12


def test_pseudo_inverse_leakage_is_substantial_on_average_over_the_3r():
    q = np.random.default_rng(8).uniform(-np.pi, np.pi, (2000, 3))
    q = q[sigma_ratio(PLANAR3R.jacobian(q)) > 1e-2]
    J, M = PLANAR3R.jacobian(q), PLANAR3R.inertia(q)
    rel = leakage(J, M, pseudo_inverse(J)) / np.sum(JMinv(J, M) ** 2, axis=(-2, -1))
    assert np.median(rel) > 0.1
    assert np.all(rel > 0)


@problem_names
@given(data=st.data(), seed=seeds)
def test_leakage_is_nonnegative_and_matches_the_right_inverse_family(name, data, seed):
    """Any n x m matrix leaks >= 0; the right inverse J^DC# + W Y leaks ||(J M^-1 J^T) Y^T W^T||^2.
    """
    J, M, _, _ = data.draw(problems(name))
    m, n = J.shape
    rng = np.random.default_rng(seed)
    arbitrary = rng.normal(size=(n, m)) * 10.0 ** rng.uniform(-3, 3)
    delta = leakage(J, M, arbitrary)
    assert np.isfinite(delta) and delta >= 0
    W = null_space_basis(J, M)
    Y = rng.normal(size=(n - m, m))
    X = dynamically_consistent_inverse(J, M) + W @ Y
    np.testing.assert_allclose(J @ X, np.eye(m), atol=EPS)
    expected = np.sum((J @ np.linalg.solve(M, J.T) @ Y.T @ W.T) ** 2)
    np.testing.assert_allclose(leakage(J, M, X), expected, rtol=1e-8,
                               atol=1e-12 * np.sum(JMinv(J, M) ** 2))


# -- null-space basis, eqs. (15)-(19) ----------------------------------------------------------
@problem_names
@given(data=st.data())
def test_null_space_basis_spans_ker_j_and_is_m_orthonormal(name, data):
    J, M, _, _ = data.draw(problems(name))
    m, n = J.shape
    W = null_space_basis(J, M)
    assert W.shape == (n, n - m)
    np.testing.assert_allclose(J @ W, 0, atol=EPS)  # eq. (15)
    np.testing.assert_allclose(W.T @ M @ W, np.eye(n - m), atol=EPS)  # eq. (16)
    # I - J^DC# J is the M-orthogonal projector onto ker J: W W^T M
    N = velocity_null_space_projector(J, dynamically_consistent_inverse(J, M))
    np.testing.assert_allclose(N, W @ W.T @ M, atol=1e-8)


@pytest.mark.parametrize("name", ["planar3r", "puma560", "matrices"])
@given(data=st.data())
def test_null_space_basis_orientation_for_s_equal_1(name, data):
    if name == "matrices":
        rng = np.random.default_rng(data.draw(seeds))
        m = data.draw(st.integers(1, 4))
        J, M = random_matrix(rng, m, m + 1), random_spd(rng, m + 1)
    else:
        J, M = data.draw(problems(name))[:2]
    W = null_space_basis(J, M)
    assert np.linalg.det(np.vstack([J, W.T @ M])) > 0


@pytest.mark.parametrize("name", ["planar4r", "matrices"])
@given(data=st.data())
def test_null_space_basis_orientation_for_s_above_1(name, data):
    """Documented choice: Z closest to T E, i.e. W^T M E = Z^T T E symmetric positive
    (semi)definite, E the last s columns of I_n."""
    if name == "matrices":
        rng = np.random.default_rng(data.draw(seeds))
        m, n = data.draw(st.sampled_from([(2, 4), (2, 5), (3, 6), (1, 4)]))
        J, M = random_matrix(rng, m, n), random_spd(rng, n)
    else:
        J, M = data.draw(problems(name))[:2]
    m, n = J.shape
    B = (null_space_basis(J, M).T @ M)[:, m:]
    np.testing.assert_allclose(B, B.T, atol=EPS)
    assert np.all(np.linalg.eigvalsh(B) >= -EPS)


def procrustes_margin(robot, q):
    """For the planar 4R, the s = 2 reference T E (E = last 2 columns of I) degenerates exactly
    where links 1 and 2 align, q2 = 0 or pi (det [J^T, M E] has the sign of sin q2); the
    documented continuity of W holds away from there. For s = 1 there is no such set."""
    return np.abs(np.sin(q[..., 1])) if robot.s > 1 else np.ones(q.shape[:-1])


@pytest.mark.parametrize("name", ["planar3r", "puma560", "planar4r"])
@given(data=st.data())
def test_null_space_basis_is_continuous_in_q(name, data):
    robot = ROBOTS[name]
    q = data.draw(regular_q(robot, margin=1e-2))
    d = data.draw(hnp.arrays(float, robot.n, elements=st.floats(-1, 1)))
    assume(np.linalg.norm(d) > 1e-3)
    d = d / np.linalg.norm(d)
    assume(procrustes_margin(robot, q) > 0.1)

    def W(x):
        return null_space_basis(robot.jacobian(x), robot.inertia(x))

    h = 1e-6
    assert np.linalg.norm(W(q + h * d) - W(q)) <= 1e4 * h  # a flip or rotation would be O(1)
    # along a path of small steps: consecutive bases M-overlap close to the identity
    path = q + np.linspace(0.0, 0.3, 301)[:, None] * d
    assume(np.all(sigma_ratio(robot.jacobian(path)) > 1e-2))
    assume(np.all(procrustes_margin(robot, path) > 0.05))
    Ws, Ms = W(path), robot.inertia(path)
    overlap = T(Ws[:-1]) @ Ms[:-1] @ Ws[1:]
    assert np.max(np.abs(overlap - np.eye(robot.s))) < 0.2


def test_null_space_basis_for_s_2_is_continuous_across_q2_equal_0_when_aligned_to_dh():
    """The pointwise s = 2 basis jumps at the regular hyperplane q2 = 0 of the 4R, and some jump
    is unavoidable for any pointwise rule W(J, M) at even s (the hairy ball theorem: see
    ``null_space_basis``). Aligned to an augmenting map's Dh it is continuous wherever [J; Dh]
    is regular, and still a basis of (15), (16)."""
    robot = ROBOTS["planar4r"]
    q = np.array([1.0, 0.0, 1.0, 1.0]) + np.array([[-1e-6], [1e-6]]) * np.ones(4) / 2
    J, M = robot.jacobian(q), robot.inertia(q)
    assert np.all(sigma_ratio(J) > 0.1)  # well inside the regular set
    assert np.linalg.norm(null_space_basis(J, M)[1] - null_space_basis(J, M)[0]) > 0.1
    Dh = T(null_space_basis(J, M)[0]) @ M[0] + 0.1  # K^T at the first point, perturbed
    assert np.all(sigma_ratio(extended_jacobian(J, Dh)) > 0.01)
    W = null_space_basis(J, M, reference=Dh)
    assert np.linalg.norm(W[1] - W[0]) < 1e-5
    np.testing.assert_allclose(J @ W, 0, atol=1e-12)
    np.testing.assert_allclose(T(W) @ M @ W, np.broadcast_to(np.eye(2), (2, 2, 2)), atol=1e-12)
    X = Dh @ W
    np.testing.assert_allclose(X, T(X), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(X) > 0)


def test_a_pointwise_s_2_basis_jumps_on_the_sphere():
    """The hairy ball theorem in action: for J(u) = u^T, u on S^2 (M = I), ker J(u) is the
    tangent plane at u and no continuous choice of W(u) exists; the pointwise rule jumps
    between some pair of nearby points of a fine grid."""
    theta, phi = np.meshgrid(np.linspace(0.05, np.pi - 0.05, 60), np.linspace(0, 2 * np.pi, 120))
    u = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)
    W = null_space_basis(u[..., None, :], np.eye(3))
    jumps = max(np.abs(np.diff(W, axis=0)).max(), np.abs(np.diff(W, axis=1)).max())
    assert jumps > 0.5  # neighbouring grid points are < 0.06 apart


# -- projectors --------------------------------------------------------------------------------
@problem_names
@given(data=st.data())
def test_null_space_projectors(name, data):
    J, M, G, Dh = data.draw(problems(name))
    m, n = J.shape
    for label, X in right_inverses(J, M, G, Dh).items():
        N = velocity_null_space_projector(J, X)
        assert N.shape == (n, n)
        np.testing.assert_allclose(J @ N, 0, atol=EPS, err_msg=label)  # J (I - J# J) = 0
        np.testing.assert_allclose(N @ N, N, atol=1e-8, err_msg=label)  # a projector
        np.testing.assert_allclose(N @ X, 0, atol=1e-8, err_msg=label)
        np.testing.assert_allclose(torque_null_space_projector(J, X), N.T, atol=0,
                                   err_msg=label)
    # for the DC inverse, null-space torques give no task acceleration
    P = torque_null_space_projector(J, dynamically_consistent_inverse(J, M))
    np.testing.assert_allclose(JMinv(J, M) @ P, 0, atol=1e-10 * np.linalg.norm(JMinv(J, M)))


# -- batching and broadcasting -----------------------------------------------------------------
def batch_calls(J, M, G, Dh):
    """name -> result of every function on (possibly batched) arguments."""
    Jp = pseudo_inverse(J)
    return {
        "pseudo_inverse": Jp,
        "weighted_pseudo_inverse": weighted_pseudo_inverse(J, G),
        "dynamically_consistent_inverse": dynamically_consistent_inverse(J, M),
        "extended_jacobian": extended_jacobian(J, Dh),
        "extended_jacobian_inverse": extended_jacobian_inverse(J, Dh),
        "damped_least_squares": damped_least_squares(J, 0.05),
        "null_space_basis": null_space_basis(J, M),
        "leakage": leakage(J, M, Jp),
        "torque_null_space_projector": torque_null_space_projector(J, Jp),
        "velocity_null_space_projector": velocity_null_space_projector(J, Jp),
    }


def loop_calls(J, M, G, Dh):
    batch = J.shape[:-2]
    per_entry = [batch_calls(J[i], M[i], G[i], Dh[i]) for i in np.ndindex(batch)]
    return {k: np.stack([r[k] for r in per_entry]).reshape(batch + per_entry[0][k].shape)
            for k in per_entry[0]}


def batch_problem(robot, q):
    J, M = robot.jacobian(q), robot.inertia(q)
    G = M @ M + np.eye(robot.n)
    if robot.s > 1:  # off the set where the s > 1 basis is not defined (see the xfail below)
        assume(np.all(procrustes_margin(robot, q.reshape(-1, robot.n)) > 0.05))
    W = null_space_basis(J, M)
    Dh = T(W) @ M + 0.1 * np.arange(robot.s * robot.n).reshape(robot.s, robot.n) / robot.n
    assume(np.all(sigma_ratio(extended_jacobian(J, Dh)) > 1e-3))
    return J, M, G, Dh


@robot_names
@given(data=st.data(), shape=st.sampled_from([(1,), (5,), (2, 3)]))
def test_a_batch_equals_a_loop_over_single_configurations(name, data, shape):
    robot = ROBOTS[name]
    q = data.draw(regular_q(robot, shape=shape))
    args = batch_problem(robot, q)
    batched, looped = batch_calls(*args), loop_calls(*args)
    for key, value in batched.items():
        assert value.shape == looped[key].shape, key
        np.testing.assert_allclose(value, looped[key], rtol=1e-10, atol=1e-12, err_msg=key)


@robot_names
@given(data=st.data())
def test_a_single_m_g_or_dh_broadcasts_against_a_batch(name, data):
    robot = ROBOTS[name]
    q = data.draw(regular_q(robot, shape=(4,)))
    q0 = data.draw(regular_q(robot))
    J, (_, M, G, Dh) = robot.jacobian(q), batch_problem(robot, q0)
    assume(np.all(sigma_ratio(extended_jacobian(J, Dh)) > 1e-3))
    many = (4, robot.n, robot.n)
    Mb, Gb, Dhb = (np.broadcast_to(M, many), np.broadcast_to(G, many),
                   np.broadcast_to(Dh, (4, robot.s, robot.n)))
    pairs = {
        "weighted": (weighted_pseudo_inverse(J, G), weighted_pseudo_inverse(J, Gb)),
        "dc": (dynamically_consistent_inverse(J, M), dynamically_consistent_inverse(J, Mb)),
        "null_space_basis": (null_space_basis(J, M), null_space_basis(J, Mb)),
        "leakage": (leakage(J, M, pseudo_inverse(J)), leakage(J, Mb, pseudo_inverse(J))),
        "extended": (extended_jacobian_inverse(J, Dh), extended_jacobian_inverse(J, Dhb)),
    }
    for key, (single, batch) in pairs.items():
        assert single.shape == batch.shape, key
        np.testing.assert_allclose(single, batch, rtol=1e-12, atol=1e-14, err_msg=key)
    # and a batch of M against a single J
    J0, M0 = robot.jacobian(q0), robot.inertia(q)
    for func in (dynamically_consistent_inverse, null_space_basis):
        got = func(J0, M0)
        assert got.shape == (4,) + func(J0, M0[0]).shape
        for i in range(4):
            np.testing.assert_allclose(got[i], func(J0, M0[i]), atol=1e-12)
    # and a batch of Dh against a single J
    Dhs = Dh + 0.05 * np.arange(4)[:, None, None]
    assume(np.all(sigma_ratio(extended_jacobian(J0, Dhs)) > 1e-3))
    got = extended_jacobian_inverse(J0, Dhs)
    assert got.shape == (4, robot.n, robot.m)
    for i in range(4):
        np.testing.assert_allclose(got[i], extended_jacobian_inverse(J0, Dhs[i]), atol=1e-12)


# -- singular configurations -------------------------------------------------------------------
SINGULAR_CALLS = {
    "pseudo_inverse": lambda J, M: pseudo_inverse(J),
    "weighted_pseudo_inverse": lambda J, M: weighted_pseudo_inverse(J, M),
    "dynamically_consistent_inverse": dynamically_consistent_inverse,
    "null_space_basis": null_space_basis,
}


@pytest.mark.parametrize("call", list(SINGULAR_CALLS))
def test_the_stretched_3r_raises_singular_configuration_error(call):
    J, M = PLANAR3R.jacobian(STRETCHED_3R), PLANAR3R.inertia(STRETCHED_3R)
    with pytest.raises(SingularConfigurationError, match="smallest singular value") as info:
        SINGULAR_CALLS[call](J, M)
    err = info.value
    assert isinstance(err, InverseError)
    assert err.name == "J" and err.index == ()
    assert 0 <= err.sigma_min < 1e-10
    assert err.ratio < err.rcond


@pytest.mark.parametrize("call", list(SINGULAR_CALLS))
@pytest.mark.parametrize("label", list(singular_jacobians()))
def test_every_singular_jacobian_raises(call, label):
    J = singular_jacobians()[label]
    M = np.eye(J.shape[-1]) + 0.1
    with pytest.raises(SingularConfigurationError, match="smallest singular value"):
        SINGULAR_CALLS[call](J, M)


@pytest.mark.parametrize("call", list(SINGULAR_CALLS))
@given(data=st.data(), shape=st.sampled_from([(5,), (2, 3)]))
def test_a_batch_with_one_singular_entry_raises_and_names_it(call, data, shape):
    q = data.draw(regular_q(PLANAR3R, shape=shape, margin=1e-3))
    index = tuple(data.draw(st.integers(0, k - 1)) for k in shape)
    q[index] = [data.draw(angle), 0.0, data.draw(st.sampled_from([0.0, np.pi]))]
    J, M = PLANAR3R.jacobian(q), PLANAR3R.inertia(q)
    with pytest.raises(SingularConfigurationError, match="smallest singular value") as info:
        SINGULAR_CALLS[call](J, M)
    assert info.value.index == index
    assert f"batch index {index}" in str(info.value)
    assert info.value.sigma_min < 1e-10


@pytest.mark.parametrize("name", list(ROBOTS))
@given(data=st.data(), seed=seeds)
def test_dh_in_the_row_space_of_j_is_an_extended_singularity(name, data, seed):
    robot = ROBOTS[name]
    q = data.draw(regular_q(robot))
    J = robot.jacobian(q)
    rng = np.random.default_rng(seed)
    Dh = rng.normal(size=(robot.s, robot.m)) @ J
    if robot.s > 1 and rng.uniform() < 0.5:  # only one row in the row space
        Dh[1:] = rng.normal(size=(robot.s - 1, robot.n))
    with pytest.raises(SingularConfigurationError, match="smallest singular value") as info:
        extended_jacobian_inverse(J, Dh)
    assert "extended Jacobian" in info.value.name
    # in a batch, the bad entry is named
    Jb = np.stack([J, J, J])
    Dhb = np.stack([T(null_space_basis(J, robot.inertia(q))) @ robot.inertia(q)] * 3)
    Dhb[2] = Dh
    with pytest.raises(SingularConfigurationError, match=r"batch index \(2,\)"):
        extended_jacobian_inverse(Jb, Dhb)


# -- invalid input -----------------------------------------------------------------------------
def indefinite(M):
    """A symmetric M with one negative eigenvalue."""
    vals, vecs = np.linalg.eigh(M)
    vals[0] = -0.5 * vals[-1]
    return (vecs * vals) @ T(vecs)


NPD_CALLS = {
    "weighted_pseudo_inverse": (weighted_pseudo_inverse, "G"),
    "dynamically_consistent_inverse": (dynamically_consistent_inverse, "M"),
    "null_space_basis": (null_space_basis, "M"),
}


@pytest.mark.parametrize("call", list(NPD_CALLS))
@pytest.mark.parametrize("name", list(ROBOTS))
def test_a_non_positive_definite_m_raises(call, name):
    robot, (func, arg) = ROBOTS[name], NPD_CALLS[call]
    q = np.array([0.4, 0.9, -0.7, 0.5][: robot.n])
    J, M = robot.jacobian(q), robot.inertia(q)
    with pytest.raises(NotPositiveDefiniteError, match=f"^{arg} must be symmetric positive") as e:
        func(J, indefinite(M))
    assert e.value.eig_min < 0 and e.value.index == ()
    with pytest.raises(NotPositiveDefiniteError):
        func(J, -M)
    with pytest.raises(NotPositiveDefiniteError):  # positive semi-definite is not enough
        func(J, np.zeros_like(M))
    # in a batch: the bad entry is named
    Ms = np.stack([M, indefinite(M), M])
    with pytest.raises(NotPositiveDefiniteError, match=r"batch index \(1,\)") as e:
        func(np.stack([J] * 3), Ms)
    assert e.value.index == (1,)
    # a non-symmetric matrix is refused too
    with pytest.raises(ValueError, match=f"^{arg} must be symmetric"):
        func(J, M + np.triu(np.ones_like(M), 1))


def valid_arguments():
    q = np.array([0.2, 0.7, -0.4])
    J, M = PLANAR3R.jacobian(q), PLANAR3R.inertia(q)
    return {"J": J, "M": M, "G": M + np.eye(3), "Dh": np.array([[0.485, -0.064, 0.107]]),
            "J_inv": pseudo_inverse(J), "damping": 0.1}


SIGNATURES = {
    pseudo_inverse: ("J",),
    weighted_pseudo_inverse: ("J", "G"),
    dynamically_consistent_inverse: ("J", "M"),
    extended_jacobian: ("J", "Dh"),
    extended_jacobian_inverse: ("J", "Dh"),
    damped_least_squares: ("J", "damping"),
    null_space_basis: ("J", "M"),
    leakage: ("J", "M", "J_inv"),
    torque_null_space_projector: ("J", "J_inv"),
    velocity_null_space_projector: ("J", "J_inv"),
}
ARRAY_ARGUMENTS = [(f, a) for f, args in SIGNATURES.items() for a in args if a != "damping"]
argument_ids = [f"{f.__name__}-{a}" for f, a in ARRAY_ARGUMENTS]


def call_with(func, **override):
    args = {**valid_arguments(), **override}
    return func(*(args[a] for a in SIGNATURES[func]))


@pytest.mark.parametrize(("func", "arg"), ARRAY_ARGUMENTS, ids=argument_ids)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_raises_value_error_naming_it(func, arg, bad):
    value = valid_arguments()[arg].copy()
    value[0, -1] = bad
    with pytest.raises(ValueError, match=f"^{arg} must be finite"):
        call_with(func, **{arg: value})


def wrong_shapes(arg):
    """Shapes that are wrong for ``arg`` with the 3R's m = 2, n = 3."""
    return {
        "J": [(3,), (3, 2), (4, 2)],  # a vector; tall (m > n)
        "M": [(3,), (2, 2), (3, 4), (4, 4)],
        "G": [(3,), (2, 2), (4, 4)],
        "Dh": [(3,), (2, 3), (1, 4)],
        "J_inv": [(2,), (2, 3), (3, 3)],
    }[arg]


@pytest.mark.parametrize(("func", "arg"), ARRAY_ARGUMENTS, ids=argument_ids)
def test_wrong_shapes_raise_value_error_naming_the_argument(func, arg):
    for shape in wrong_shapes(arg):
        with pytest.raises(ValueError, match=f"^{arg} must") as info:
            call_with(func, **{arg: np.ones(shape) + np.eye(*shape[-2:]) if len(shape) > 1
                               else np.ones(shape)})
        assert not isinstance(info.value, InverseError)
    with pytest.raises(ValueError, match=f"^{arg} must be a numeric array"):
        call_with(func, **{arg: "not a matrix"})


@pytest.mark.parametrize("func", [f for f in SIGNATURES if len(SIGNATURES[f]) > 1
                                  and SIGNATURES[f][1] != "damping"], ids=lambda f: f.__name__)
def test_incompatible_batches_raise_value_error(func):
    args = valid_arguments()
    second = SIGNATURES[func][1]
    with pytest.raises(ValueError):
        call_with(func, J=np.stack([args["J"]] * 3),
                  **{second: np.stack([args[second]] * 2)})


# -- never NaN or inf silently -----------------------------------------------------------------
@st.composite
def hard_problem(draw):
    """Random J with rows scaled by up to 1e-14 or nearly repeated, M with cond up to 1e6."""
    m, n = draw(st.sampled_from(SHAPES))
    rng = np.random.default_rng(draw(seeds))
    J = rng.uniform(-1, 1, (m, n)) * 10.0 ** draw(st.integers(-3, 3))
    J[-1] *= 10.0 ** -draw(st.integers(0, 14))
    if m > 1 and draw(st.booleans()):
        J[-1] = J[0] * (1 + 10.0 ** -draw(st.integers(0, 16)))
    M = random_spd(rng, n, cond=10.0 ** draw(st.integers(0, 6)))
    Dh = rng.uniform(-1, 1, (n - m, n))
    if draw(st.booleans()):
        Dh[0] = rng.uniform(-1, 1, m) @ J + 10.0 ** -draw(st.integers(0, 16))
    return J, M, Dh


@given(problem=hard_problem())
def test_results_are_finite_or_a_typed_error_is_raised(problem):
    J, M, Dh = problem
    m = J.shape[0]
    calls = {
        "pinv": (lambda: pseudo_inverse(J), True),
        "weighted": (lambda: weighted_pseudo_inverse(J, M), True),
        "dc": (lambda: dynamically_consistent_inverse(J, M), True),
        "extended": (lambda: extended_jacobian_inverse(J, Dh), True),
        "null_space_basis": (lambda: null_space_basis(J, M), False),
        "dls": (lambda: damped_least_squares(J, 1e-3), False),
    }
    for label, (call, right_inverse) in calls.items():
        try:
            X = call()
        except InverseError:
            assert label != "dls"
            continue
        assert np.all(np.isfinite(X)), label
        if right_inverse:  # accurate to ~ eps cond, not eps cond^2
            np.testing.assert_allclose(J @ X, np.eye(m), atol=1e-4, err_msg=label)
            delta = leakage(J, M, X)
            assert np.isfinite(delta) and delta >= 0
        if label == "null_space_basis":
            np.testing.assert_allclose(X.T @ M @ X, np.eye(X.shape[-1]), atol=1e-6)
            assert np.max(np.abs(J @ X)) <= 1e-8 * np.linalg.norm(J) * np.linalg.norm(X)


# -- units: J, M and Dh at any scale give the same inverses and basis (issue 20, item 4) -----------
scales = st.floats(1e-200, 1e200).filter(lambda x: x > 0)


@problem_names
@given(data=st.data(), a=scales, b=scales, c=scales)
def test_inverses_and_basis_do_not_depend_on_the_units(name, data, a, b, c):
    """J -> a J, M and G -> b M, Dh -> c Dh: J^# -> J^# / a, W -> W / sqrt(b), J^E# -> J^E# / a,
    to rounding, from 1e-200 to 1e200 (forming J J^T or det S at 1e200 overflowed to NaN)."""
    J, M, G, Dh = data.draw(problems(name))
    W, Wab = null_space_basis(J, M), null_space_basis(J * a, M * b) * np.sqrt(b)
    np.testing.assert_allclose(Wab @ T(Wab), W @ T(W), rtol=1e-9, atol=1e-9)
    if J.shape[-1] - J.shape[-2] == 1:  # s = 1: the orientation is fixed too (s > 1 may jump)
        np.testing.assert_allclose(Wab, W, rtol=1e-9, atol=1e-9)
    pairs = [(pseudo_inverse(J * a) * a, pseudo_inverse(J)),
             (weighted_pseudo_inverse(J * a, G * b) * a, weighted_pseudo_inverse(J, G)),
             (dynamically_consistent_inverse(J * a, M * b) * a,
              dynamically_consistent_inverse(J, M)),
             (extended_jacobian_inverse(J * a, Dh * c) * a, extended_jacobian_inverse(J, Dh))]
    for scaled, unit in pairs:
        np.testing.assert_allclose(scaled, unit, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("scale", [1e-200, 1e200])
def test_null_space_basis_of_a_huge_or_tiny_jacobian_is_finite(scale):
    J, M = PLANAR3R.jacobian(np.array([0.3, 0.4, 0.5])), np.eye(3)
    W = null_space_basis(J * scale, M)
    assert np.all(np.isfinite(W))
    np.testing.assert_allclose(W, null_space_basis(J, M), atol=1e-12)


@pytest.mark.parametrize("scale", [1e-200, 1e200])
def test_singular_jacobian_is_singular_at_any_scale(scale):
    with pytest.raises(SingularConfigurationError):
        pseudo_inverse(scale * np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]))
    with pytest.raises(SingularConfigurationError):
        null_space_basis(scale * PLANAR3R.jacobian(STRETCHED_3R), np.eye(3))
