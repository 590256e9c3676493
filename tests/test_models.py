"""The two model bugs an independent check found (issue 20): the pose task's J'q' near q_ref, and
dry friction the MuJoCo backend kept but ikgym's model lacks."""

from __future__ import annotations

import numpy as np
import pytest

from ikgym.robots.presets import panda, xarm7

pytest.importorskip("pinocchio")


def fd_jdot_qd(arm, q, qd, h):
    """d/dt J(q + t qd) qd at t = 0, by central differences of the analytic J."""
    return (arm.jacobian(q + h * qd) - arm.jacobian(q - h * qd)) / (2 * h) @ qd


@pytest.mark.parametrize("make", [panda, xarm7])
@pytest.mark.parametrize("angle", [1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 2.5e-3, 9e-3, 2e-2, 0.3])
def test_pose_jdot_qd_is_the_derivative_of_j_at_small_angles(make, angle):
    """At rotation angles 1e-7 .. 0.3 rad from q_ref and |q'| = 8 rad/s, J'q' equals the central
    difference of J along q' (Pinocchio's Hlog3 was off by up to 3e-4 here below 2.5e-3 rad)."""
    arm = make()
    rng = np.random.default_rng(int(angle * 1e9) % 2**32)
    for _ in range(3):
        direction = rng.normal(size=arm.n)
        q = arm.q_ref + angle * direction / np.linalg.norm(direction)
        qd = rng.normal(size=arm.n)
        qd *= 8.0 / np.linalg.norm(qd)
        h = 1e-4 / 8.0
        expected = fd_jdot_qd(arm, q, qd, h)
        got = arm.terms(q, qd).Jdot_qd
        np.testing.assert_allclose(got, expected, atol=1e-6 * max(1.0, np.abs(expected).max()))


def test_mujoco_acceleration_equals_the_model_on_the_xarm7():
    """The xArm7 URDF's friction="1" must not become dry friction in MuJoCo: its acceleration
    under the same torques equals M^-1 (tau - C q' - D), at rest and in motion."""
    pytest.importorskip("mujoco")
    import mujoco

    from ikgym.envs.mujoco_arm import MujocoArm

    arm = xarm7()
    rng = np.random.default_rng(5)
    for qd0 in (np.zeros(arm.n), rng.normal(size=arm.n)):
        q0 = arm.q_ref + 0.2 * rng.normal(size=arm.n)
        sim = MujocoArm(arm, q0, qd0)
        t = arm.terms(q0, qd0)
        tau = t.bias + 0.5 * rng.normal(size=arm.n)  # gravity held, a small push
        sim.data.qfrc_applied[:] = tau
        mujoco.mj_forward(sim.model, sim.data)
        np.testing.assert_allclose(sim.data.qacc, np.linalg.solve(t.M, tau - t.bias), atol=1e-6)
