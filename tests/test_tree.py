"""The compiled kinematic tree (robots/tree.py) against Pinocchio and finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

pin = pytest.importorskip("pinocchio")
from ikgym.robots import panda, ur5, xarm7  # noqa: E402
from ikgym.robots.tree import log3, tree_terms  # noqa: E402

ARMS = {
    "panda pose": lambda: panda("pose"),
    "panda position": lambda: panda("position"),
    "xarm7 pose": lambda: xarm7("pose"),
    "xarm7 position": lambda: xarm7("position"),
    "ur5 position": lambda: ur5("position"),
    "ur5 pose": lambda: ur5("pose"),
    "ur5 x-y": lambda: ur5("position", axes=(0, 1), armature=np.full(6, 0.3)),
    # the fingers unlocked: two prismatic joints, the task on a finger
    "panda fingers": lambda: _panda_fingers(),
}


def _panda_fingers():
    """The Panda with its fingers free (two prismatic joints), the task on a finger."""
    from ikgym.robots.presets import shipped_urdf
    from ikgym.robots.urdf import UrdfArm

    return UrdfArm(shipped_urdf("panda_description/urdf/panda.urdf"), "panda_leftfinger",
                   "position", gravity=(0.3, -1.0, -9.81))


_BUILT: dict = {}


def arm(name):
    if name not in _BUILT:
        _BUILT[name] = ARMS[name]()
    return _BUILT[name]


def compiled_terms(robot, q, qd):
    _, (P1, P2, _, _) = robot.compiled_model()
    q, qd = np.atleast_2d(q), np.atleast_2d(qd)
    N, n, m = q.shape[0], robot.n, robot.m
    out = (np.empty((N, m)), np.empty((N, m, n)), np.empty((N, n, n)), np.empty((N, m)),
           np.empty((N, n)))
    tree_terms(q, qd, P1, P2, *out)
    return out


def close(got, want, tol=1e-12, name=""):
    """|got - want| <= tol max(1, |want|): the 1e-12 of the brief, relative to the scale."""
    scale = max(1.0, float(np.abs(want).max()))
    err = float(np.abs(np.asarray(got) - np.asarray(want)).max())
    assert err <= tol * scale, f"{name}: max error {err:.3g} (scale {scale:.3g})"


def draw(robot, data, speed=3.0):
    lo, hi = robot.joint_limits
    u = np.array(data.draw(st.lists(st.floats(0, 1), min_size=robot.n, max_size=robot.n)))
    v = np.array(data.draw(st.lists(st.floats(-speed, speed), min_size=robot.n,
                                    max_size=robot.n)))
    return lo + u * (hi - lo), v


@pytest.mark.parametrize("name", list(ARMS))
@given(data=st.data())
def test_tree_equals_pinocchio(name, data):
    robot = arm(name)
    q, qd = draw(robot, data)
    y, J, M, Jdq, bias = (a[0] for a in compiled_terms(robot, q, qd))
    model, pdata = robot._model, robot._model.createData()
    close(M, robot._symmetric(pin.crba(model, pdata, q)), name="M")
    close(bias, pin.nonLinearEffects(model, pdata, q, qd), name="bias")
    close(bias - pin.computeGeneralizedGravity(model, pdata, q)
          - pin.nonLinearEffects(model, pdata, q, qd)
          + pin.computeGeneralizedGravity(model, pdata, q), 0 * bias, name="C q'")
    ref = robot.terms(q, qd)  # the numpy path (Pinocchio's frame algorithms)
    if robot.task == "pose" and _near_pi(robot, q):
        # Pinocchio's log3 loses digits within ~1e-2 of pi (3e-12 at pi - 7e-3, where exp3 of
        # the kernel's phi gives R back to 4e-16): check phi by exp3, the rows by differences
        close(y[:3], ref.y[:3], name="position")
        close(J[:3], ref.J[:3], name="position rows of J")
        close(pin.exp3(y[3:]), robot._R_ref.T @ robot._placement(q).rotation, name="exp3(phi)")
        h, e = 1e-6, np.random.default_rng(0).normal(size=robot.n)
        fd = compiled_terms(robot, q + h * e, qd)[0][0] - compiled_terms(robot, q - h * e, qd)[0][0]
        close(J @ e, fd / (2 * h), tol=1e-6, name="J e")
        return
    close(y, ref.y, name="y")
    close(J, ref.J, name="J")
    if robot.task == "position":  # the pose rows' J'q' are checked by differences below
        close(Jdq, ref.Jdot_qd, name="J'q'")


def _near_pi(robot, q, margin=0.1) -> bool:
    """Whether the pose task's relative rotation at q is within ``margin`` of pi."""
    Rrel = robot._R_ref.T @ robot._placement(q).rotation
    angle = np.arccos(np.clip((np.trace(Rrel) - 1.0) / 2.0, -1.0, 1.0))
    return angle > np.pi - margin


def jdot_by_differences(robot, q, qd, h=1e-4):
    """d/dt J(q + t q') q' at t = 0, Richardson-extrapolated central differences."""
    def J_at(t):
        return compiled_terms(robot, q + t * qd, qd)[1][0]

    d1 = (J_at(h) - J_at(-h)) / (2 * h)
    d2 = (J_at(h / 2) - J_at(-h / 2)) / h
    return (4 * d2 - d1) / 3 @ qd


@pytest.mark.parametrize("name", ["panda pose", "xarm7 pose", "ur5 pose", "panda fingers"])
@given(data=st.data())
def test_jdot_is_the_derivative_of_j(name, data):
    robot = arm(name)
    q, qd = draw(robot, data)
    if robot.task == "pose" and _near_pi(robot, q):
        return  # log3 is not smooth at pi
    Jdq = compiled_terms(robot, q, qd)[3][0]
    close(Jdq, jdot_by_differences(robot, q, qd), tol=1e-7, name="J'q'")


@pytest.mark.parametrize("name", ["panda pose", "xarm7 pose"])
@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-6, 1e-4, 3e-3, 9e-3, 1.1e-2, 0.1])
def test_pose_jdot_at_small_rotation_angles(name, angle):
    """Near q_ref (where the envs start) phi is small: J'q' stays the derivative of J there,
    on both sides of the series threshold (issue: Pinocchio's Hlog3 is off below ~1e-3 rad)."""
    robot = arm(name)
    rng = np.random.default_rng(int(angle * 1e9) % 1000)
    direction = rng.normal(size=robot.n)
    q = robot.q_ref.copy()
    if angle:
        # scale a joint step so that the frame turns by about `angle`
        step = direction / np.linalg.norm(direction)
        omega = compiled_terms(robot, q, step)[1][0][3:] @ step
        q = q + step * angle / max(np.linalg.norm(omega), 1e-12)
    qd = rng.normal(size=robot.n) * 4.0
    got = compiled_terms(robot, q, qd)[3][0]
    close(got, jdot_by_differences(robot, q, qd, h=1e-3), tol=1e-7, name=f"J'q' at {angle}")


@given(st.lists(st.floats(-1, 1), min_size=3, max_size=3), st.floats(0, np.pi))
def test_log3_inverts_the_exponential(axis, angle):
    u = np.array(axis)
    if np.linalg.norm(u) < 1e-3:
        return
    phi = u / np.linalg.norm(u) * angle
    out = np.empty(3)
    th = log3(pin.exp3(phi), out)
    assert abs(th - angle) <= 1e-12
    if angle < np.pi - 1e-6:
        close(out, phi, tol=1e-10, name="log3")
    else:  # at pi, phi and -phi are the same rotation
        close(pin.exp3(out), pin.exp3(phi), tol=1e-10, name="exp3(log3)")


def test_pose_near_pi_is_exact():
    """The Panda at a relative rotation of pi - 7.4e-3 rad (found by hypothesis): the kernel's
    phi gives R_rel back through exp3 to 1e-15; Pinocchio's log3 is 3e-12 off there."""
    robot = arm("panda pose")
    lo, hi = robot.joint_limits
    q = lo + np.array([0.0, 0.78125, 0.77734375, 0.8046875, 0.158203125, 0.0546875,
                       0.6875]) * (hi - lo)
    Rrel = robot._R_ref.T @ robot._placement(q).rotation
    phi = np.empty(3)
    assert np.pi - 1e-2 < log3(Rrel, phi) < np.pi
    close(pin.exp3(phi), Rrel, tol=1e-15, name="exp3(phi)")
    close(phi, pin.log3(Rrel), tol=1e-11, name="phi vs Pinocchio")
    close(compiled_terms(robot, q, np.zeros(robot.n))[0][0][3:], phi, tol=1e-15, name="y")
