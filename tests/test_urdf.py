"""UrdfArm (Pinocchio) against PlanarArm, MuJoCo and finite differences; presets; bad input."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from ikgym.robots import ROBOTS, PlanarArm, make_robot
from ikgym.robots.urdf import planar_urdf, without_geometry

pin = pytest.importorskip("pinocchio")
from ikgym.robots import UrdfArm, panda, ur5, xarm7  # noqa: E402

LENGTHS, MASSES = (1.0, 0.8, 0.6), (1.0, 2.0, 0.5)


@pytest.fixture(scope="module")
def planar_pair(tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "planar3r.urdf"
    path.write_text(planar_urdf(LENGTHS, MASSES))
    return UrdfArm(path, "tip", axes=(0, 1), gravity=(0, -9.81, 0)), PlanarArm(LENGTHS, MASSES)


@pytest.fixture(scope="module")
def arm():
    return panda("position")


def random_q(robot, shape, seed=0):
    lo, hi = robot.joint_limits
    return np.random.default_rng(seed).uniform(lo, hi, shape + (robot.n,))


def test_planar_urdf_equals_planar_arm(planar_pair):
    urdf, ref = planar_pair
    rng = np.random.default_rng(0)
    q, qd = rng.uniform(-3, 3, (2, 5, 3)), rng.normal(size=(2, 5, 3))
    for got, want, name in zip(urdf.terms(q, qd), ref.terms(q, qd), ref.terms(q, qd)._fields,
                               strict=True):
        assert got.shape == want.shape, name
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, err_msg=name)
    np.testing.assert_allclose(urdf.gravity(q), ref.gravity(q), atol=1e-12)
    np.testing.assert_allclose(urdf.coriolis(q, qd), ref.coriolis(q, qd), atol=1e-12)
    np.testing.assert_allclose(urdf.jacobian_derivative(q), ref.jacobian_derivative(q), atol=1e-8)
    np.testing.assert_allclose(urdf.inertia_derivative(q), ref.inertia_derivative(q), atol=1e-8)


@pytest.mark.parametrize("task", ["position", "pose"])
def test_jacobian_and_jdot_are_derivatives_of_k(task):
    robot = panda(task)
    q = random_q(robot, (3,), seed=1)
    q[:, 5] = 1.5  # keep the relative rotation clear of pi, where log3 is not smooth
    qd = np.random.default_rng(2).normal(size=q.shape)
    h, eye = 1e-6, np.eye(robot.n)
    J_fd = np.stack([(robot.forward(q + h * e) - robot.forward(q - h * e)) / (2 * h)
                     for e in eye], axis=-1)
    t = robot.terms(q, qd)
    np.testing.assert_allclose(t.J, J_fd, atol=1e-7)
    np.testing.assert_allclose(t.J, robot.jacobian(q), atol=1e-14)
    np.testing.assert_allclose(t.y, robot.forward(q), atol=1e-14)
    Jdot_fd = np.einsum("...ij,...j->...i",
                        (robot.jacobian(q + h * qd) - robot.jacobian(q - h * qd)) / (2 * h), qd)
    np.testing.assert_allclose(t.Jdot_qd, Jdot_fd, atol=1e-7)
    np.testing.assert_allclose(t.bias, robot.coriolis(q, qd) + robot.gravity(q), atol=1e-12)


@pytest.mark.parametrize("make", [panda, xarm7, ur5])
def test_presets_against_mujoco(make):
    """M, C q' + D and J against MuJoCo reading the same URDF (meshes dropped, locked joints
    fixed): the Panda, the xArm7 and the UR5."""
    mujoco = pytest.importorskip("mujoco")
    arm = make(task="position")
    model = mujoco.MjModel.from_xml_string(without_geometry(arm.urdf, arm.locked_joints))
    assert tuple(model.joint(i).name for i in range(model.njnt)) == arm.joint_names
    data = mujoco.MjData(model)
    body = model.body(arm.ee_frame).id
    rng = np.random.default_rng(3)
    for q in random_q(arm, (10,), seed=3):
        data.qpos[:], data.qvel[:] = q, rng.normal(size=arm.n)
        mujoco.mj_forward(model, data)
        M = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, M)
        jacp = np.zeros((3, model.nv))
        mujoco.mj_jac(model, data, jacp, None, data.xpos[body], body)
        t = arm.terms(q, data.qvel.copy())
        np.testing.assert_allclose(t.M, M, atol=1e-8)
        np.testing.assert_allclose(t.bias, data.qfrc_bias, atol=1e-8)
        np.testing.assert_allclose(t.J, jacp, atol=1e-8)
        np.testing.assert_allclose(t.y, data.xpos[body], atol=1e-12)


def test_presets():
    p, pp, x, u = panda(), panda("position"), xarm7(), ur5()
    assert (p.n, p.m, p.s, pp.s, x.n, x.s, u.n, u.s) == (7, 6, 1, 4, 7, 1, 6, 3)
    assert p.urdf.endswith("panda.urdf") and p.ee_frame == "panda_hand_tcp"
    assert p.joint_limits[0][3] == pytest.approx(-3.0718)
    assert isinstance(make_robot("ur5"), UrdfArm)


def test_listing_the_presets_does_not_import_pinocchio():
    import subprocess

    code = ("import sys, ikgym.robots as r; assert {'panda', 'xarm7', 'ur5'} <= set(r.ROBOTS); "
            "import ikgym.fitting, ikgym.inverses; assert 'pinocchio' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_missing_extra_is_named(monkeypatch):
    from ikgym.robots import MissingExtra, urdf

    monkeypatch.setitem(sys.modules, "pinocchio", None)
    monkeypatch.setattr(urdf, "_PIN", [])
    with pytest.raises(MissingExtra, match=r"robots extra.*pip install -e '\.\[robots\]'"):
        ROBOTS["panda"]()


def test_bad_input(tmp_path, arm):
    with pytest.raises(ValueError, match="does not exist; pass the path"):
        UrdfArm(tmp_path / "nope.urdf", "tip")
    path = tmp_path / "p.urdf"
    path.write_text(planar_urdf())
    with pytest.raises(ValueError, match="unknown frame 'hand'.*choose one of .*tip"):
        UrdfArm(path, "hand")
    with pytest.raises(ValueError, match=r"unknown joint\(s\) elbow; choose among joint1"):
        UrdfArm(path, "tip", locked_joints=("elbow",))
    with pytest.raises(ValueError, match="m = 6 coordinates but the arm has only n = 3"):
        UrdfArm(path, "tip", task="pose")
    with pytest.raises(ValueError, match="unknown task 'orientation'"):
        UrdfArm(path, "tip", task="orientation")
    with pytest.raises(ValueError, match="axes must be distinct"):
        UrdfArm(path, "tip", axes=(0, 0))
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(ValueError, match="cannot read URDF"):
        UrdfArm(bad, "a")
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 7\)"):
        arm.jacobian(np.zeros(6))


def test_akb_puma_urdf_is_the_akb_model(tmp_path):
    """Pinocchio and MuJoCo on the URDF built from the AKB link table give robots.akb's M (motor
    inertias as armature), the gradient of its potential, and the printed k(q)'s (x, y)."""
    from ikgym.robots import Puma560
    from ikgym.robots.akb import AKB_MOTOR, akb_inertia, akb_potential
    from ikgym.robots.urdf import akb_puma_urdf

    path = tmp_path / "puma.urdf"
    path.write_text(akb_puma_urdf())
    arm = UrdfArm(path, "link4", axes=(0, 1), armature=AKB_MOTOR)
    q = np.random.default_rng(4).uniform(0, np.pi / 2, (6, 4))
    np.testing.assert_allclose(arm.inertia(q), akb_inertia(q), atol=1e-12)
    np.testing.assert_allclose(arm.forward(q), Puma560().forward(q)[:, :2], atol=1e-12)
    h, eye = 1e-6, np.eye(4)
    D = np.stack([(akb_potential(q + h * e) - akb_potential(q - h * e)) / (2 * h) for e in eye],
                 axis=-1)
    np.testing.assert_allclose(arm.gravity(q), D, atol=1e-7)
    mujoco = pytest.importorskip("mujoco")
    from ikgym.envs.mujoco_arm import MujocoArm

    sim = MujocoArm(arm, q[0], np.zeros(4))
    M = np.zeros((4, 4))
    mujoco.mj_fullM(sim.model, sim.data, M)
    np.testing.assert_allclose(M, akb_inertia(q[0]), atol=1e-12)
    with pytest.raises(ValueError, match="armature must be 4 non-negative"):
        UrdfArm(path, "link4", armature=-AKB_MOTOR)


def test_puma_hold_on_mujoco_keeps_the_order_of_the_inverses():
    """MuJoCo integrates the AKB PUMA, the controller uses the printed model: the DC inverse
    still holds the hand best, the Ritz EJ next, pinv worst (as on the analytic backend)."""
    pytest.importorskip("mujoco")
    from ikgym.envs import DynamicEnv

    disp = {}
    for inverse in ("dc", "ej", "pinv"):
        env = DynamicEnv("puma560", inverse, "hold", backend="mujoco", duration=2.0)
        env.reset(seed=0)
        d = []
        while True:
            *_, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
            d.append(info["ee_displacement"])
            if terminated or truncated:
                break
        assert not terminated
        disp[inverse] = max(d)
    # MuJoCo moves the AKB arm, not the printed model the controller uses: the DC hold is no
    # longer exact (on the analytic backend it holds to ~1e-13 m)
    assert 1e-8 < disp["dc"] < 1e-3 and disp["dc"] < disp["ej"] < disp["pinv"]
    with pytest.raises(ValueError, match="backend='mujoco' needs a URDF arm .* or the PUMA"):
        DynamicEnv("planar3r", "dc", backend="mujoco")


def test_coriolis_is_the_christoffel_form_of_dm(arm):
    """Pinocchio's C q' (nonLinearEffects - gravity) equals the base class's Christoffel symbols
    of the finite-difference dM/dq, and M' - 2C is skew-symmetric (passivity)."""
    from ikgym.robots import Manipulator

    q = random_q(arm, (3,), seed=5)
    qd = np.random.default_rng(6).normal(size=q.shape)
    np.testing.assert_allclose(arm.coriolis(q, qd), Manipulator._coriolis(arm, q, qd), atol=1e-7)
    C = arm.coriolis_matrix(q, qd)
    Mdot = np.einsum("...klr,...r->...kl", arm.inertia_derivative(q), qd)
    S = Mdot - 2 * C
    np.testing.assert_allclose(S, -np.swapaxes(S, -1, -2), atol=1e-7)
