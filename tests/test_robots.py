"""Property tests for the manipulator models (robots/): derivatives against finite differences,
the structure of the dynamics (M = M^T > 0, passivity, D = dV/dq) and the paper's closed forms.

Every property is checked on a batch of configurations per hypothesis example, so one example
exercises the batched code path as well.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ikgym.robots import Manipulator, PlanarArm, Puma560

from conftest import ROBOTS, H, central_difference

PLANAR = {k: v for k, v in ROBOTS.items() if isinstance(v, PlanarArm)}
PLANAR_3R = {k: v for k, v in PLANAR.items() if v.n == 3}

robots = pytest.mark.parametrize("robot", ROBOTS.values(), ids=ROBOTS.keys())
planar_robots = pytest.mark.parametrize("robot", PLANAR.values(), ids=PLANAR.keys())
planar_3r = pytest.mark.parametrize("robot", PLANAR_3R.values(), ids=PLANAR_3R.keys())

BATCH, N_MAX = 8, 4  # configurations per example; the largest n among ROBOTS


def _batch(lo, hi, **kw):
    """A (BATCH, N_MAX) array of floats in [lo, hi]; a robot takes the first n columns."""
    return arrays(np.float64, (BATCH, N_MAX),
                  elements=st.floats(lo, hi, allow_nan=False, allow_infinity=False, **kw))


q_any = _batch(-np.pi, np.pi)
q_box = _batch(0.0, np.pi / 2, exclude_min=True, exclude_max=True)  # the paper's region Q
qd_any = _batch(-5.0, 5.0)

FD_TOL = 1e-7


def mdot(robot: Manipulator, q, qd):
    """M'(q, q') = sum_r dM/dq_r q'_r."""
    return np.einsum("...klr,...r->...kl", robot.inertia_derivative(q), qd)


# -- kinematics ---------------------------------------------------------------------------------
@robots
@given(q=q_any)
def test_jacobian_matches_finite_differences(robot, q):
    q = q[:, : robot.n]
    J = robot.jacobian(q)
    assert J.shape == (BATCH, robot.m, robot.n)
    np.testing.assert_allclose(J, central_difference(robot.forward, q), atol=FD_TOL)


@robots
@given(q=q_any)
def test_jacobian_derivative_matches_finite_differences(robot, q):
    q = q[:, : robot.n]
    dJ = robot.jacobian_derivative(q)
    assert dJ.shape == (BATCH, robot.m, robot.n, robot.n)
    np.testing.assert_allclose(dJ, central_difference(robot.jacobian, q), atol=FD_TOL)
    # second partials commute: d_r J_ij = d_r d_j k_i = d_j J_ir
    np.testing.assert_allclose(dJ, np.swapaxes(dJ, -1, -2), atol=1e-12)


@robots
@given(q=q_any, qd=qd_any)
def test_jacobian_dot(robot, q, qd):
    q, qd = q[:, : robot.n], qd[:, : robot.n]
    Jd = robot.jacobian_dot(q, qd)
    assert Jd.shape == (BATCH, robot.m, robot.n)
    np.testing.assert_allclose(
        Jd, np.einsum("...ijr,...r->...ij", robot.jacobian_derivative(q), qd), atol=1e-12)
    # J'(q, q') = d/dt J(q + t q') at t = 0
    fd = (robot.jacobian(q + H * qd) - robot.jacobian(q - H * qd)) / (2 * H)
    np.testing.assert_allclose(Jd, fd, atol=1e-6)


def test_batch_shapes_and_single_configuration():
    for robot in ROBOTS.values():
        q = np.linspace(0.1, 0.9, 2 * 3 * robot.n).reshape(2, 3, robot.n)
        assert robot.forward(q).shape == (2, 3, robot.m)
        assert robot.inertia(q).shape == (2, 3, robot.n, robot.n)
        assert robot.inertia_derivative(q).shape == (2, 3, robot.n, robot.n, robot.n)
        assert robot.gravity(q).shape == (2, 3, robot.n)
        # a batch is the stack of its single evaluations
        np.testing.assert_allclose(robot.inertia(q)[1, 2], robot.inertia(q[1, 2]), atol=1e-14)
        np.testing.assert_allclose(robot.jacobian(q)[0, 1], robot.jacobian(q[0, 1]), atol=1e-14)


@planar_robots
@given(q=q_any)
def test_planar_forward_is_sum_of_link_vectors(robot, q):
    q = q[:, : robot.n]
    th = np.cumsum(q, axis=-1)
    expected = np.stack([(robot.lengths * np.cos(th)).sum(-1),
                         (robot.lengths * np.sin(th)).sum(-1)], axis=-1)
    np.testing.assert_allclose(robot.forward(q), expected, atol=1e-12)


@given(q=q_any)
def test_puma_forward_is_the_printed_expression(q):
    s1, s2, s3 = np.sin(q[:, :3]).T
    c1, c2, c3 = np.cos(q[:, :3]).T
    r = s2 * (0.4331 * c3 + 0.0203 * s3) + c2 * (0.4318 - 0.0203 * c3 + 0.4331 * s3)
    expected = np.stack([-0.1501 * s1 + c1 * r, 0.1501 * c1 + s1 * r, q[:, 3]], axis=-1)
    np.testing.assert_allclose(Puma560().forward(q), expected, atol=1e-12)


# -- inertia ------------------------------------------------------------------------------------
@robots
@given(q=q_any)
def test_inertia_derivative_matches_finite_differences(robot, q):
    q = q[:, : robot.n]
    dM = robot.inertia_derivative(q)
    assert dM.shape == (BATCH, robot.n, robot.n, robot.n)
    np.testing.assert_allclose(dM, central_difference(robot.inertia, q), atol=FD_TOL)


def _assert_spd(M):
    np.testing.assert_allclose(M, np.swapaxes(M, -1, -2), rtol=0, atol=1e-12)
    eig = np.linalg.eigvalsh(M)
    assert np.all(eig > 1e-9 * np.abs(eig).max(axis=-1, keepdims=True)), eig.min()
    np.linalg.cholesky(M)  # raises LinAlgError if not positive definite


@robots
@given(q=q_box)
def test_inertia_spd_on_paper_region(robot, q):
    _assert_spd(robot.inertia(q[:, : robot.n]))


@robots
@given(q=q_any)
def test_inertia_spd_everywhere(robot, q):
    _assert_spd(robot.inertia(q[:, : robot.n]))


# -- Coriolis and passivity ---------------------------------------------------------------------
@robots
@given(q=q_any, qd=qd_any)
def test_passivity_mdot_minus_2c_skew(robot, q, qd):
    q, qd = q[:, : robot.n], qd[:, : robot.n]
    N = mdot(robot, q, qd) - 2 * robot.coriolis_matrix(q, qd)
    np.testing.assert_allclose(N, -np.swapaxes(N, -1, -2), atol=1e-10)
    # and M' = C + C^T, the same statement for the symmetric part
    C = robot.coriolis_matrix(q, qd)
    np.testing.assert_allclose(mdot(robot, q, qd), C + np.swapaxes(C, -1, -2), atol=1e-10)


@robots
@given(q=q_any, qd=qd_any)
def test_coriolis_is_lagrangian(robot, q, qd):
    """C q' = M' q' - d/dq (1/2 q'^T M q'), the Euler-Lagrange form, by finite differences."""
    q, qd = q[:, : robot.n], qd[:, : robot.n]

    def kinetic(qq):
        return 0.5 * np.einsum("...k,...kl,...l->...", qd, robot.inertia(qq), qd)

    expected = np.einsum("...kl,...l->...k", mdot(robot, q, qd), qd) - central_difference(
        kinetic, q)
    np.testing.assert_allclose(robot.coriolis(q, qd), expected, atol=1e-6)


@robots
@given(q=q_any, qd=qd_any, tau=_batch(-10.0, 10.0))
def test_acceleration_solves_the_equation_of_motion(robot, q, qd, tau):
    q, qd, tau = q[:, : robot.n], qd[:, : robot.n], tau[:, : robot.n]
    qdd = robot.acceleration(q, qd, tau)
    lhs = (np.einsum("...kl,...l->...k", robot.inertia(q), qdd)
           + robot.coriolis(q, qd) + robot.gravity(q))
    np.testing.assert_allclose(lhs, tau, atol=1e-8)


# -- gravity ------------------------------------------------------------------------------------
def planar_potential(robot: PlanarArm, q):
    """V(q) = g sum_i m_i y_i, y_i = sum_{j<i} l_j sin(theta_j) + l_i/2 sin(theta_i)."""
    th = np.cumsum(q, axis=-1)
    ly = robot.lengths * np.sin(th)
    y_com = np.cumsum(ly, axis=-1) - 0.5 * ly
    return robot.g * (robot.masses * y_com).sum(-1)


@planar_robots
@given(q=q_any)
def test_planar_gravity_is_gradient_of_potential(robot, q):
    q = q[:, : robot.n]
    expected = central_difference(lambda qq: planar_potential(robot, qq), q)
    np.testing.assert_allclose(robot.gravity(q), expected, atol=FD_TOL)


@planar_robots
def test_planar_gravity_zero_hanging_and_scales_with_g(robot):
    hanging = np.zeros(robot.n)
    hanging[0] = -np.pi / 2
    np.testing.assert_allclose(robot.gravity(hanging), 0.0, atol=1e-12)
    # stretched horizontally, joint 1 carries the whole weight moment g sum_i m_i x_i
    x_com = np.cumsum(robot.lengths) - 0.5 * robot.lengths
    horizontal = robot.gravity(np.zeros(robot.n))
    assert horizontal[0] == pytest.approx(robot.g * (robot.masses * x_com).sum(), rel=1e-12)
    doubled = PlanarArm(robot.lengths, robot.masses, gravity=2 * robot.g)
    np.testing.assert_allclose(doubled.gravity(np.full(robot.n, 0.3)),
                               2 * robot.gravity(np.full(robot.n, 0.3)), rtol=1e-12)


@given(q=q_any)
def test_puma_gravity_is_a_gradient(q):
    robot = Puma560()
    D = robot.gravity(q)
    np.testing.assert_array_equal(D[:, 0], 0.0)
    np.testing.assert_array_equal(D[:, 3], 0.0)
    dD = central_difference(robot.gravity, q)  # [..., k, r] = d D_k / d q_r
    np.testing.assert_allclose(dD, np.swapaxes(dD, -1, -2), atol=FD_TOL)


def test_puma_gravity_printed_constants():
    """D2 = g1 c2 + g2 s23 + g3 s2 + g4 c23, D3 = g2 s23 + g4 c23 with AKB's g1..g4."""
    g1, g2, g3, g4 = -37.2, -8.44, 1.02, 0.249
    q = np.array([0.3, 0.7, -1.1, 2.0])
    s2, c2, s23, c23 = np.sin(0.7), np.cos(0.7), np.sin(-0.4), np.cos(-0.4)
    np.testing.assert_allclose(
        Puma560().gravity(q),
        [0.0, g1 * c2 + g2 * s23 + g3 * s2 + g4 * c23, g2 * s23 + g4 * c23, 0.0], atol=1e-12)


# -- the paper's closed forms -------------------------------------------------------------------
def paper_3r_inertia(lengths, masses, q):
    """M of the planar 3R as printed in Section 5.1 (M11, M12, M13, M22, M33), with M23 from the
    uniform-rod model: the kinetic energy of rod 3 in the joint-2/3 velocities gives

    .. math:: M_{23} = m_3 (l_3^2 / 3 + l_2 l_3 \\cos q_3 / 2).
    """
    (l1, l2, l3), (m1, m2, m3) = lengths, masses
    c2, c3, c23 = np.cos(q[..., 1]), np.cos(q[..., 2]), np.cos(q[..., 1] + q[..., 2])
    M11 = ((l3**2 * m3 + l2**2 * (m2 + 3 * m3) + l1**2 * (m1 + 3 * (m2 + m3))) / 3
           + l1 * l2 * (m2 + 2 * m3) * c2 + l2 * l3 * m3 * c3 + l1 * l3 * m3 * c23)
    M12 = (2 * (l3**2 * m3 + l2**2 * (m2 + 3 * m3)) + 3 * l1 * l2 * (m2 + 2 * m3) * c2
           + 3 * l3 * m3 * (2 * l2 * c3 + l1 * c23)) / 6
    M13 = l3 * m3 * (2 * l3 + 3 * l2 * c3 + 3 * l1 * c23) / 6
    M22 = (l3**2 * m3 + l2**2 * (m2 + 3 * m3)) / 3 + l2 * l3 * m3 * c3
    M23 = m3 * (l3**2 / 3 + l2 * l3 * c3 / 2)
    M33 = l3**2 * m3 / 3 + 0 * c3
    return np.stack([np.stack([M11, M12, M13], -1),
                     np.stack([M12, M22, M23], -1),
                     np.stack([M13, M23, M33], -1)], -2)


@planar_3r
@given(q=q_any)
def test_3r_inertia_matches_paper(robot, q):
    q = q[:, :3]
    M = robot.inertia(q)
    expected = paper_3r_inertia(robot.lengths, robot.masses, q)
    for k, j in [(0, 0), (0, 1), (0, 2), (1, 1), (2, 2)]:  # printed in the paper
        np.testing.assert_allclose(M[:, k, j], expected[:, k, j], atol=1e-12,
                                   err_msg=f"M{k + 1}{j + 1}")
    np.testing.assert_allclose(M[:, 1, 2], expected[:, 1, 2], atol=1e-12, err_msg="M23")
    np.testing.assert_allclose(M[:, 2, 1], expected[:, 1, 2], atol=1e-12, err_msg="M32")


def rod_inertia(robot: PlanarArm, q):
    """M = sum_i m_i Jc_i^T Jc_i + I_i s_i s_i^T for rods, with Jc_i = d(com_i)/dq taken by
    finite differences of the centre-of-mass positions and s_i = d theta_i / dq = [k <= i]."""
    n = robot.n

    def com(qq):
        th = np.cumsum(qq, axis=-1)
        u = np.stack([np.cos(th), np.sin(th)], axis=-1) * robot.lengths[:, None]
        return np.cumsum(u, axis=-2) - 0.5 * u  # [..., i, xy]

    Jc = central_difference(com, q)  # [..., i, xy, k]
    S = np.tril(np.ones((n, n)))  # S[i, k] = [k <= i]
    rot = robot.masses * robot.lengths**2 / 12
    return (np.einsum("i,...iak,...ial->...kl", robot.masses, Jc, Jc)
            + np.einsum("i,ik,il->kl", rot, S, S))


@planar_robots
@given(q=q_any)
def test_planar_inertia_from_rod_kinetic_energy(robot, q):
    q = q[:, : robot.n]
    np.testing.assert_allclose(robot.inertia(q), rod_inertia(robot, q), atol=1e-7)


@given(q=q_any)
def test_puma_inertia_matches_paper(q):
    s2, s3 = np.sin(q[:, 1]), np.sin(q[:, 2])
    c2, c3 = np.cos(q[:, 1]), np.cos(q[:, 2])
    s23, c23 = np.sin(q[:, 1] + q[:, 2]), np.cos(q[:, 1] + q[:, 2])
    M = Puma560().inertia(q)
    z = np.zeros_like(s2)
    expected = {
        (0, 0): 2.57 + 1.38 * c2**2 + 0.3 * s23**2 + 0.744 * c2 * s23,
        (0, 1): 0.69 * s2 - 0.134 * c23 + 0.0238 * c2,
        (0, 2): -0.134 * c23 - 0.00397 * s23,
        (0, 3): z, (1, 3): z, (2, 3): z,
        (1, 1): 6.79 + 0.744 * s3,
        (1, 2): 0.333 + 0.372 * s3 - 0.011 * c3,
        (2, 2): 1.16 + z,
        (3, 3): 0.2 + z,
    }
    for (k, j), val in expected.items():
        np.testing.assert_allclose(M[:, k, j], val, atol=1e-12, err_msg=f"M{k + 1}{j + 1}")
        np.testing.assert_allclose(M[:, j, k], val, atol=1e-12, err_msg=f"M{j + 1}{k + 1}")


# -- bad input ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"lengths": (1.0, 0.0, 1.0)}, "lengths"),
        ({"lengths": (1.0, -0.5, 1.0)}, "lengths"),
        ({"lengths": (1.0, np.inf, 1.0)}, "lengths"),
        ({"lengths": (1.0, np.nan, 1.0)}, "lengths"),
        ({"lengths": "abc"}, "lengths"),
        ({"lengths": ((1.0, 1.0), (1.0, 1.0))}, "lengths"),
        ({"lengths": (1.0,), "masses": (1.0,)}, "lengths"),
        ({"lengths": (), "masses": ()}, "lengths"),
        ({"masses": (1.0, 0.0, 1.0)}, "masses"),
        ({"masses": (1.0, 1.0, -2.0)}, "masses"),
        ({"masses": (1.0, 1.0)}, "masses"),
        ({"masses": (1.0, 1.0, 1.0, 1.0)}, "masses"),
        ({"lengths": (1.0, 1.0), "masses": (1.0, 1.0, 1.0)}, "masses"),
        ({"gravity": np.nan}, "gravity"),
        ({"gravity": (0.0, -9.81)}, "gravity"),
    ],
)
def test_planar_arm_rejects_bad_parameters(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        PlanarArm(**kwargs)


@robots
@pytest.mark.parametrize(
    "method", ["forward", "jacobian", "jacobian_derivative", "inertia", "inertia_derivative",
               "gravity"])
def test_rejects_bad_q(robot, method):
    f = getattr(robot, method)
    n = robot.n
    for bad in (np.zeros(n - 1), np.zeros(n + 1), np.zeros((5, n + 1)), 0.3, np.zeros((n, 0))):
        with pytest.raises(ValueError, match=r"^q\b.*shape"):
            f(bad)
    q = np.full((3, n), 0.2)
    q[1, -1] = np.nan
    with pytest.raises(ValueError, match=r"^q\b.*finite"):
        f(q)
    with pytest.raises(ValueError, match=r"^q\b.*finite"):
        f(np.full(n, np.inf))
    with pytest.raises(ValueError, match=r"^q\b"):
        f(["a"] * n)


@robots
def test_rejects_bad_qd_and_tau(robot):
    n = robot.n
    q = np.full(n, 0.2)
    qd = np.full(n, 0.1)
    for method in (robot.jacobian_dot, robot.coriolis_matrix, robot.coriolis):
        with pytest.raises(ValueError, match=r"^qd\b.*shape"):
            method(q, np.zeros(n + 1))
        with pytest.raises(ValueError, match=r"^qd\b.*finite"):
            method(q, np.full(n, np.nan))
        with pytest.raises(ValueError, match=r"^q\b.*finite"):
            method(np.full(n, np.nan), qd)
    with pytest.raises(ValueError, match=r"^tau\b.*shape"):
        robot.acceleration(q, qd, np.zeros(n - 1))
    with pytest.raises(ValueError, match=r"^tau\b.*finite"):
        robot.acceleration(q, qd, np.full(n, np.nan))
    with pytest.raises(ValueError, match=r"^qd\b"):
        robot.acceleration(q, np.full(n, np.inf), np.zeros(n))


def test_puma_gravity_matches_the_potential_of_the_akb_link_data():
    """Independent check of D(q) and its sign convention: V = g sum_i m_i z_com_i over the
    Armstrong-Khatib-Burdick link masses and centres of mass (as tabulated in Corke's
    puma560akb, ikgym.robots.akb), differentiated numerically, agrees
    with the quoted constants to 0.1 N m (a fit gives -37.23 c2 - 8.48 s23 + 1.02 s2 + 0.249 c23
    against -37.2, -8.44, 1.02, 0.249: the wrist's share of g2 is the difference)."""
    from ikgym.robots.akb import akb_potential as potential

    q = np.random.default_rng(560).uniform(-np.pi, np.pi, (50, 4))
    h = 1e-6
    D_akb = np.stack([(potential(q + h * e) - potential(q - h * e)) / (2 * h)
                      for e in np.eye(4)], axis=-1)
    np.testing.assert_allclose(Puma560().gravity(q), D_akb, atol=0.1)
