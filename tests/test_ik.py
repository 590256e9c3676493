"""ikgym.ik: RepeatableIK against the env's extended Jacobian, the AugmentingMapTasks' Jacobians
against finite differences, and the peers' probed right inverses against J and Dh."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ikgym.envs.inverse_choice import ExtendedJacobian
from ikgym.fitting import AugmentingMap, Linear, Polynomial
from ikgym.ik import RepeatableIK
from ikgym.robots import MissingExtra

from conftest import PUMA, R3, central_difference

PANDA_READY = np.array((0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4))


def _panda():
    pytest.importorskip("pinocchio")
    from ikgym.robots import panda

    return panda()


def _random_map(n, s, seed=0, degree=2):
    rng = np.random.default_rng(seed)
    basis = Polynomial(n, degree)
    return AugmentingMap(basis, rng.normal(size=(basis.p, s)))


@pytest.mark.parametrize("name", ["planar3r", "puma560", "panda"])
def test_velocity_equals_the_env_extended_jacobian(name):
    """q' of RepeatableIK equals the env's ExtendedJacobian.velocity on J# (y_d' - gamma e),
    batched, to 1e-12, for a linear and a non-linear (quadratic) map."""
    robot = {"planar3r": R3, "puma560": PUMA}.get(name) or _panda()
    center = PANDA_READY if name == "panda" else np.full(robot.n, 0.7)
    rng = np.random.default_rng(1)
    q = center + rng.uniform(-0.3, 0.3, (5, robot.n))
    y_d = robot.forward(q) + rng.uniform(-0.05, 0.05, (5, robot.m))
    yd_dot = rng.uniform(-0.2, 0.2, (5, robot.m))
    for ritz_map in (AugmentingMap(Linear(robot.n), rng.normal(size=(robot.n, robot.s))),
                     _random_map(robot.n, robot.s, seed=2)):
        ik = RepeatableIK(robot, ritz_map, gain=0.5)
        env = ExtendedJacobian(robot, ritz_map)
        v = yd_dot - 0.5 * (robot.forward(q) - y_d)
        want = env.velocity(q, robot.jacobian(q), v, np.zeros((5, env.action_dim)))
        got = ik.velocity(q, y_d, yd_dot)
        assert got.shape == (5, robot.n)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        np.testing.assert_allclose(ik.velocity(q[0], y_d[0], yd_dot[0]), want[0], atol=1e-12)


def test_velocity_broadcasts_over_leading_axes():
    ik = RepeatableIK(R3, AugmentingMap(Linear(3), [0.485, -0.064, 0.107]))
    q = np.random.default_rng(0).uniform(0.2, 1.2, (4, 2, 3))
    out = ik.velocity(q, [0.5, 1.5], [0.0, 0.1])
    assert out.shape == (4, 2, 3)
    np.testing.assert_allclose(out[1, 0], ik.velocity(q[1, 0], [0.5, 1.5], [0.0, 0.1]))


def test_track_closes_the_cycle_and_keeps_h():
    """On a closed path the joints come back (the EJ is repeatable) and h(q) stays put."""
    from ikgym.envs.tasks import CYCLE, Reference

    ik = RepeatableIK("planar3r")  # fits its own map
    corners = np.array(CYCLE["planar3r"])
    ref = Reference.cycle(R3.forward(corners), cycles=2, segment_time=2.0)
    times = np.linspace(0.0, ref.duration, 61)
    q = ik.track(corners[0], ref, times)
    assert q.shape == (61, 3)
    assert np.linalg.norm(q[-1] - q[0]) < 1e-5
    assert np.ptp(ik.map.h(q)) < 1e-6
    assert np.max(np.linalg.norm(R3.forward(q) - ref(times)[0], axis=-1)) < 1e-4


def test_bad_input_is_one_clear_error():
    ik = RepeatableIK(R3, AugmentingMap(Linear(3), [0.485, -0.064, 0.107]))
    with pytest.raises(ValueError, match="y_d must end in the m = 2"):
        ik.velocity([0.1, 0.2, 0.3], [1.0, 2.0, 3.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="gain must be"):
        RepeatableIK(R3, ik.map, gain=float("nan"))
    with pytest.raises(ValueError, match="ritz_map is for n = 3"):
        RepeatableIK(PUMA, ik.map)
    with pytest.raises(ValueError, match="times must be"):
        ik.track([0.1, 0.2, 0.3], lambda t: ([1.0, 1.0], [0.0, 0.0]), [0.0, 0.0])


# -- the tasks in mink's and pink's interfaces ---------------------------------------------
def _library(name):
    pytest.importorskip("pinocchio")
    try:
        import importlib

        return importlib.import_module(f"ikgym.ik.{name}")
    except MissingExtra:
        pytest.skip("the peers extra is not installed")


@pytest.mark.parametrize("library", ["mink", "pink"])
@given(seed=st.integers(0, 2**16))
def test_augmenting_map_task_jacobian_is_the_derivative_of_its_error(library, seed):
    lib = _library(library)
    robot = _panda()
    ik = (lib.MinkIK if library == "mink" else lib.PinkIK)(
        robot, 0.05, q0=PANDA_READY, ritz_map=_random_map(7, 1, seed))
    task = (ik.constraints)[0]
    task.max_correction = None  # the unclipped error (the clip: test_repeatability_task.py)
    q = PANDA_READY + np.random.default_rng(seed).uniform(-0.3, 0.3, 7)

    def error(x):
        ik.configuration.update(x)
        return task.compute_error(ik.configuration)

    ik.configuration.update(q)
    J = task.compute_jacobian(ik.configuration)
    np.testing.assert_allclose(J, central_difference(error, q), rtol=0, atol=1e-7)
    ik.configuration.update(PANDA_READY)
    np.testing.assert_allclose(task.compute_error(ik.configuration), 0.0, atol=1e-15)


@pytest.mark.parametrize("library", ["mink", "pink"])
@pytest.mark.parametrize("robot_name", ["planar3r", "panda"])
def test_probed_right_inverse(library, robot_name):
    """The posture solver's J#_eff is close to a right inverse of J (up to its damping: mink's
    example's Tikhonov 1e-3 keeps J J#_eff up to ~0.2 from I on the Panda with the constraint);
    with the augmenting map as a constraint, Dh J#_eff = 0 to the QP's precision, as for J^E#."""
    lib = _library(library)
    robot = R3 if robot_name == "planar3r" else _panda()
    q0 = np.array([np.pi / 6, np.pi / 2, np.pi / 3]) if robot.n == 3 else PANDA_READY
    q = q0 + 0.05
    cls = lib.MinkIK if library == "mink" else lib.PinkIK
    J = robot.jacobian(q)
    X = cls(robot, 0.05, q0=q0).right_inverse(q)
    assert X.shape == (robot.n, robot.m)
    np.testing.assert_allclose(J @ X, np.eye(robot.m), atol=0.05)
    ritz_map = AugmentingMap(Linear(robot.n), np.random.default_rng(3).normal(
        size=(robot.n, robot.s)))
    X = cls(robot, 0.05, q0=q, ritz_map=ritz_map).right_inverse(q)  # on h(q) = h(q0)
    np.testing.assert_allclose(ritz_map.Dh(q) @ X, 0.0, atol=1e-6)
    np.testing.assert_allclose(J @ X, np.eye(robot.m), atol=0.25)


def test_the_puma_is_refused_with_the_reason():
    lib = _library("mink")
    with pytest.raises(ValueError, match="no frame task of mink or pink"):
        lib.MinkIK(PUMA, 0.05, q0=np.zeros(4))
