"""MJCF arms (robots/mjcf.py): every term from MuJoCo equals the Pinocchio Panda's when MuJoCo
compiles the same URDF (the fingers free in MuJoCo's model, locked in Pinocchio's), J and J'q'
equal finite differences of k and J, the env on the MuJoCo Panda is the Pinocchio Panda's env,
and `ikgym fit --mjcf` fits a model file."""

from __future__ import annotations

import json

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("pinocchio")

from ikgym.benchmarks.cli import main  # noqa: E402
from ikgym.robots import MjcfArm, make_robot, panda  # noqa: E402
from ikgym.robots.presets import PANDA_READY  # noqa: E402
from ikgym.robots.urdf import without_geometry  # noqa: E402

ARM = [f"panda_joint{i}" for i in range(1, 8)]
TWO_LINKS = ('<mujoco><worldbody><body><joint name="a" type="hinge" axis="0 0 1" range="-3 3"/>'
             '<geom size=".1" mass="1"/><body pos="1 0 0"><joint name="b" type="hinge" '
             'axis="0 0 1" range="-3 3"/><geom size=".1" mass="1"/><site name="tip" '
             'pos="1 0 0"/></body></body><body name="free"><freejoint name="loose"/>'
             '<geom size=".1" mass="1"/></body></worldbody></mujoco>')


@pytest.fixture(scope="module")
def arms():
    pin = panda()
    return pin, make_robot("panda-mjcf")


def _states(arm, count=6, seed=0):
    rng = np.random.default_rng(seed)
    lo, hi = arm.joint_limits
    return lo + (hi - lo) * rng.random((count, arm.n)), rng.normal(size=(count, arm.n))


def _relative(a, b) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def test_every_term_equals_the_pinocchio_pandas(arms):
    pin, mj = arms
    q, qd = _states(pin)
    assert mj.n == pin.n == 7 and mj.m == pin.m == 6
    np.testing.assert_array_equal(np.array(mj.joint_limits), np.array(pin.joint_limits))
    a, b = mj.terms(q, qd), pin.terms(q, qd)
    for name in a._fields:
        assert _relative(getattr(a, name), getattr(b, name)) < 1e-12, name
    for f in ("forward", "jacobian", "inertia", "gravity"):
        assert _relative(getattr(mj, f)(q), getattr(pin, f)(q)) < 1e-12, f
    assert _relative(mj.coriolis(q, qd), pin.coriolis(q, qd)) < 1e-12


@pytest.mark.parametrize("task", ["position", "pose"])
def test_the_jacobian_and_its_rate_are_finite_differences(task):
    arm = make_robot("panda-mjcf") if task == "pose" else MjcfArm(
        mujoco.MjModel.from_xml_string(without_geometry(panda().urdf)), body="panda_hand_tcp",
        joints=ARM, q_ref=PANDA_READY)
    q, qd = _states(arm, 3, seed=1)
    h = 1e-6
    for x, v in zip(q, qd, strict=True):
        J = arm.jacobian(x)
        fd = np.column_stack([(arm.forward(x + h * e) - arm.forward(x - h * e)) / (2 * h)
                              for e in np.eye(arm.n)])
        np.testing.assert_allclose(J, fd, rtol=0, atol=1e-8)
        Jdot_fd = (arm.jacobian(x + h * v) - arm.jacobian(x - h * v)) / (2 * h)
        np.testing.assert_allclose(arm.terms(x, v).Jdot_qd, Jdot_fd @ v, rtol=0, atol=1e-7)


def test_an_mjcf_file_loads_and_the_fingers_stay_at_qpos0(arms, tmp_path):
    _, mj = arms
    path = tmp_path / "panda.xml"
    mujoco.mj_saveLastXML(str(path), mujoco.MjModel.from_xml_string(
        without_geometry(panda().urdf)))
    arm = MjcfArm(path, body="panda_hand_tcp", joints=ARM, task="pose", q_ref=PANDA_READY)
    assert repr(arm).startswith("MjcfArm('panda.xml', body='panda_hand_tcp'")
    q, _ = _states(arm)
    # the saved file prints inertias and rotations to 6 digits: the same arm to that precision
    assert _relative(arm.inertia(q), mj.inertia(q)) < 1e-5
    assert _relative(arm.forward(q), mj.forward(q)) < 1e-5
    moved = MjcfArm(path, body="panda_hand_tcp", joints=ARM, task="pose", q_ref=PANDA_READY,
                    qpos0=np.r_[np.zeros(7), 0.04, 0.04])
    np.testing.assert_allclose(moved.forward(q), arm.forward(q))  # fingers do not move the hand
    assert not np.allclose(moved.inertia(q), arm.inertia(q))  # but they carry mass elsewhere


def test_a_site_task_of_selected_joints_among_others():
    arm = MjcfArm(mujoco.MjModel.from_xml_string(TWO_LINKS), site="tip", joints=["a", "b"],
                  axes=(0, 1))
    np.testing.assert_allclose(arm.forward([np.pi / 2, 0.0]), [0.0, 2.0], atol=1e-12)
    np.testing.assert_allclose(arm.jacobian([0.0, 0.0]), [[0.0, 0.0], [2.0, 1.0]], atol=1e-12)
    assert arm.gravity([0.0, 0.0]) == pytest.approx([0.0, 0.0])  # gravity along the joint axes


@pytest.mark.parametrize("kwargs,match", [
    ({"site": "tip", "body": "free"}, "one of them"),
    ({}, "one of them"),
    ({"site": "nose"}, "unknown site 'nose'; choose one of tip"),
    ({"site": "tip", "joints": ["a", "c"]}, "unknown joint"),
    ({"site": "tip", "joints": ["a", "a"]}, "distinct"),
    ({"site": "tip", "joints": ["a", "loose"]}, "loose are not hinge or slide"),
    ({"site": "tip", "joints": ["a", "b"], "task": "wrench"}, "unknown task"),
    ({"site": "tip", "joints": ["a", "b"], "axes": (0, 0)}, "distinct coordinates"),
    ({"site": "tip", "joints": ["a", "b"]}, "m = 3 coordinates but the arm has only n = 2"),
    ({"site": "tip", "joints": ["a", "b"], "axes": (0, 1), "qpos0": [0.0]},
     "qpos0 must have shape"),
])
def test_bad_arguments_say_what_to_change(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MjcfArm(mujoco.MjModel.from_xml_string(TWO_LINKS), **kwargs)


def test_a_joint_without_range_and_hostile_files_are_refused(tmp_path):
    free = TWO_LINKS.replace(' range="-3 3"', "", 1)
    with pytest.raises(ValueError, match="have no range"):
        MjcfArm(mujoco.MjModel.from_xml_string(free), site="tip", joints=["a", "b"],
                axes=(0, 1))
    with pytest.raises(ValueError, match="does not exist"):
        MjcfArm(tmp_path / "none.xml", site="tip")
    bomb = tmp_path / "bomb.xml"
    bomb.write_text('<!DOCTYPE m [<!ENTITY a "aaaa">]>' + TWO_LINKS)
    with pytest.raises(ValueError, match="DOCTYPE"):
        MjcfArm(bomb, site="tip")
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body>")
    with pytest.raises(ValueError, match="cannot load"):
        MjcfArm(broken, site="tip")


def test_the_env_on_the_mujoco_panda_is_the_pinocchio_pandas(arms):
    from ikgym.envs.kinematic import KinematicEnv
    from ikgym.envs.panda import ritz_map

    ritz = ritz_map("pose", "linear", 1)
    traces = []
    for arm in arms:
        env = KinematicEnv(arm, "ej", "reach", ritz_map=ritz, kernel="numpy")
        obs, _ = env.reset(seed=0)
        trace = [obs]
        for _ in range(40):
            obs, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
            trace.append(obs)
        traces.append(np.array(trace))
    np.testing.assert_allclose(traces[1], traces[0], rtol=0, atol=1e-12)


def test_ikgym_fit_fits_an_mjcf_file(tmp_path, capsys):
    path = tmp_path / "panda.xml"
    mujoco.mj_saveLastXML(str(path), mujoco.MjModel.from_xml_string(
        without_geometry(panda().urdf)))
    argv = ["fit", "--mjcf", str(path), "--body", "panda_hand_tcp", "--joints", ",".join(ARM),
            "--task", "pose", "--points", "256", "--json", "--quiet"]
    assert main(argv) == 0
    fitted = json.loads(capsys.readouterr().out)
    from ikgym.fitting import fit

    expected = fit(MjcfArm(path, body="panda_hand_tcp", joints=ARM, task="pose"), "linear",
                   degree=2, points=256).map.coefficients
    np.testing.assert_allclose(fitted["coefficients"], expected, rtol=1e-12)
    assert main(["fit", "--mjcf", str(path), "--robot", "puma560", "--site", "x"]) != 0
    assert "--mjcf gives the arm: leave out --robot" in capsys.readouterr().err


def test_the_benchs_hold_on_the_mujoco_panda_has_the_pinocchio_pandas_settings():
    """The bench's hold scenario reads its settings by the robot's scenario, so
    ``--robot panda-mjcf`` holds as ``--robot panda`` does."""
    from ikgym.benchmarks.scenarios import make_env

    urdf, mjcf = (make_env("hold", r, "pinv", None, quick=True, cycles=1).unwrapped
                  for r in ("panda", "panda-mjcf"))
    assert mjcf.core.gamma0_gain == urdf.core.gamma0_gain != 0.0
    assert mjcf.core.q_ref.tolist() == urdf.core.q_ref.tolist()
