"""RepeatabilityTask (ikgym.ik.mink, ikgym.ik.pink) in models that are not the bare arm: the
9-coordinate Panda with its fingers free, two Pandas side by side, a Panda on a floating base;
its Jacobian against finite differences of its error, the bounded first step, the targets,
the alias, the repr and every refusal."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

for _extra in ("mink", "pink", "mujoco", "pinocchio", "qpsolvers", "daqp"):
    pytest.importorskip(_extra, reason="the peers extra is not installed")

import mink  # noqa: E402
import mujoco  # noqa: E402
import pink  # noqa: E402
import pinocchio as pin  # noqa: E402

from ikgym.envs.scenarios_panda import CYCLE_Q  # noqa: E402
from ikgym.fitting import AugmentingMap, Linear, Polynomial  # noqa: E402
from ikgym.ik import mink as ik_mink  # noqa: E402
from ikgym.ik import pink as ik_pink  # noqa: E402
from ikgym.ik.peers import MAX_CORRECTION  # noqa: E402
from ikgym.robots import panda  # noqa: E402
from ikgym.robots.presets import shipped_urdf  # noqa: E402
from ikgym.robots.urdf import without_geometry  # noqa: E402

URDF = shipped_urdf("panda_description/urdf/panda.urdf")
ARM = [f"panda_joint{i}" for i in range(1, 8)]
FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
HAND = "panda_hand_tcp"
DT, LEG_STEPS, CYCLES = 0.05, 40, 10  #: the bench's cycle: dt, 2 s legs, K = 10
Q0 = np.array(CYCLE_Q[0])
FINGERS_AT = np.array([0.02, 0.015])  #: finger openings inside their limits [0, 0.04] m
LIBRARIES = {"mink": ik_mink, "pink": ik_pink}


def published_panda_map() -> AugmentingMap:
    """The bench's ej-ritz map of the Panda as the published results hold it (no refit)."""
    path = Path(__file__).resolve().parents[1] / "docs" / "results" / "peers.json"
    ritz = AugmentingMap.from_dict(
        json.loads(path.read_text())["bench"]["panda"]["ritz_maps"]["panda/mink+ritz"])
    assert (ritz.n, ritz.s) == (7, 1) and "panda" in ritz.meta["robot"]
    return ritz


MAP = published_panda_map()


def random_map(seed: int, s: int = 2) -> AugmentingMap:
    basis = Polynomial(7, 2)
    return AugmentingMap(basis, np.random.default_rng(seed).normal(size=(basis.p, s)))


# -- the models ---------------------------------------------------------------------------
def two_pandas_urdf(path: Path) -> Path:
    """Two Pandas 0.8 m apart on a world link, every link and joint name prefixed with "left_"
    or "right_", written to ``path`` (one URDF for MuJoCo and Pinocchio)."""
    source = ET.parse(URDF).getroot()
    robot = ET.Element("robot", name="two_pandas")
    ET.SubElement(robot, "link", name="world")
    for side, y in (("left", 0.4), ("right", -0.4)):
        arm = ET.fromstring(ET.tostring(source))
        for element in arm.iter():
            if element.tag in ("link", "joint") and element.get("name"):
                element.set("name", f"{side}_{element.get('name')}")
            if element.tag in ("parent", "child"):
                element.set("link", f"{side}_{element.get('link')}")
            if element.tag == "mimic":
                element.set("joint", f"{side}_{element.get('joint')}")
        mount = ET.SubElement(robot, "joint", name=f"{side}_mount", type="fixed")
        ET.SubElement(mount, "parent", link="world")
        ET.SubElement(mount, "child", link=f"{side}_panda_link0")
        ET.SubElement(mount, "origin", xyz=f"0 {y} 0", rpy="0 0 0")
        robot.extend(e for e in arm if e.tag in ("link", "joint"))
    path.write_text(ET.tostring(robot, encoding="unicode"))
    return path


def mujoco_model(urdf=URDF, fixed=(), floating=False):
    if not floating:
        return mujoco.MjModel.from_xml_string(without_geometry(urdf, fixed))
    spec = mujoco.MjSpec.from_string(without_geometry(urdf, fixed))
    spec.worldbody.first_body().add_freejoint().name = "root_joint"
    return spec.compile()


def pinocchio_model(urdf=URDF, fixed=(), floating=False):
    if fixed:  # the package's bare Panda: the fingers locked
        assert tuple(fixed) == tuple(FINGERS)
        return ik_pink.pinocchio_model(panda())
    if floating:
        return pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    return pin.buildModelFromUrdf(str(urdf))


MODELS = {"mink": mujoco_model, "pink": pinocchio_model}


_FLOATING = {}


def _floating(library):
    """The Panda (fingers free) on a free joint named root_joint: nq = 16, nv = 15."""
    if library not in _FLOATING:
        _FLOATING[library] = MODELS[library](floating=True)
        assert (_FLOATING[library].nq, _FLOATING[library].nv) == (16, 15)
    return _FLOATING[library]


def configuration(library, model, q=None):
    if library == "mink":
        return mink.Configuration(model, q)
    return pink.Configuration(model, model.createData(), pin.neutral(model) if q is None else q)


def arm_q(library, model, arm=Q0, fingers=FINGERS_AT, prefix=""):
    """A configuration of ``model`` with ``arm`` on the (prefixed) arm joints, ``fingers`` on
    its fingers, the rest neutral (a floating base at the identity)."""
    q = configuration(library, model).q.copy()
    for name, value in zip(ARM + FINGERS, np.r_[arm, fingers], strict=True):
        q[_qpos(library, model, prefix + name)] = value
    return q


def _qpos(library, model, name):
    if library == "mink":
        return model.jnt_qposadr[model.joint(name).id]
    return model.joints[model.getJointId(name)].idx_q


def tangent_difference(library, model, f, q, h=1e-6):
    """d f / d v at q by central differences along the model's tangent (integrate)."""
    nv = model.nv

    def step(v):
        if library == "mink":
            out = q.copy()
            mujoco.mj_integratePos(model, out, v, 1.0)
            return out
        return pin.integrate(model, q, v)

    return np.stack([(f(step(h * e)) - f(step(-h * e))) / (2 * h) for e in np.eye(nv)], -1)


# -- the loop of mink's and pink's examples ----------------------------------------------
class Loop:
    """One library's IK loop as its examples write it: a FrameTask on the hand whose target
    moves along the closed path of hand poses A -> B -> C -> A (rest to rest), one solve_ik
    per step (daqp; mink's example damping 1e-3 and ConfigurationLimit, pink's defaults), the
    RepeatabilityTask as an equality constraint."""

    def __init__(self, library, model, task, q0):
        self.library, self.model, self.task = library, model, task
        self.configuration = configuration(library, model, q0)
        if library == "mink":
            self.hand = mink.FrameTask(HAND, "body", position_cost=1.0, orientation_cost=1.0,
                                       lm_damping=1.0)
        else:
            self.hand = pink.tasks.FrameTask(HAND, position_cost=1.0, orientation_cost=1.0,
                                             lm_damping=1.0)

    def pose(self) -> pin.SE3:
        if self.library == "mink":
            T = self.configuration.get_transform_frame_to_world(HAND, "body")
            return pin.SE3(T.rotation().as_matrix(), T.translation())
        return self.configuration.get_transform_frame_to_world(HAND).copy()

    def aim(self, target: pin.SE3) -> None:
        if self.library == "mink":
            self.hand.set_target(mink.SE3.from_rotation_and_translation(
                mink.SO3.from_matrix(target.rotation), target.translation))
        else:
            self.hand.set_target(target)

    def velocity(self) -> np.ndarray:
        if self.library == "mink":
            return mink.solve_ik(self.configuration, [self.hand], DT, "daqp", damping=1e-3,
                                 constraints=[self.task])
        return pink.solve_ik(self.configuration, [self.hand], DT, solver="daqp",
                             constraints=[self.task])

    def step(self) -> np.ndarray:
        v = self.velocity()
        self.configuration.integrate_inplace(v, DT)
        return v

    def cycles(self, corners, cycles=CYCLES) -> np.ndarray:
        """q after ``cycles`` closed cycles through the hand poses ``corners``."""
        for _ in range(cycles):
            for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
                for k in range(1, LEG_STEPS + 1):
                    tau = k / LEG_STEPS
                    s = tau * tau * (3 - 2 * tau)
                    self.aim(a * pin.exp6(s * pin.log6(a.actInv(b))))
                    self.step()
        return self.configuration.q.copy()


def corner_poses(library, model):
    """The hand's poses at the corners of the bench's Panda cycle (:data:`CYCLE_Q`)."""
    loop = Loop(library, model, None, None)
    poses = []
    for q in map(np.array, CYCLE_Q):
        loop.configuration.update(q if model.nq == 7 else arm_q(library, model, q))
        poses.append(loop.pose())
    return poses


@pytest.fixture(scope="module")
def bare_drift():
    """|q_arm - q0| after the K cycles on the bare arm (fingers locked: nq = 7), per library."""
    out = {}
    for library, make in MODELS.items():
        model = make(fixed=FINGERS)
        assert model.nq == 7
        task = LIBRARIES[library].RepeatabilityTask(MAP, Q0, model=model)
        q = Loop(library, model, task, Q0).cycles(corner_poses(library, model))
        out[library] = np.linalg.norm(q - Q0)
    return out


@pytest.mark.parametrize("library", ["mink", "pink"])
def test_nine_coordinate_panda_drifts_as_the_bare_arm(library, bare_drift):
    """The 9-coordinate Panda (fingers free, not locked), the task on its 7 arm joints by name:
    after the bench's K = 10 cycles the arm is as far from q0 as the bare arm's (to 1e-12
    rad; measured: equal to 1e-15 or closer), h is held, and the fingers have not moved."""
    model = MODELS[library]()
    assert (model.nq, model.nv) == (9, 9)
    task = LIBRARIES[library].RepeatabilityTask(MAP, joints=ARM, model=model)
    q0 = arm_q(library, model)
    loop = Loop(library, model, task, q0)
    task.set_target_from_configuration(loop.configuration)
    q = loop.cycles(corner_poses(library, model))
    arm = [_qpos(library, model, name) for name in ARM]
    fingers = [_qpos(library, model, name) for name in FINGERS]
    drift = np.linalg.norm(q[arm] - Q0)
    assert 0 < drift < 1e-4  # near q0 (the posture task leaves 1.2e-3 and 4.7e-3: peers.md)
    assert abs(drift - bare_drift[library]) < 1e-12, (drift, bare_drift[library])
    np.testing.assert_allclose(MAP.h(q[arm]), MAP.h(Q0), atol=1e-12)
    np.testing.assert_array_equal(q[fingers], FINGERS_AT)


@pytest.mark.parametrize("library", ["mink", "pink"])
def test_a_start_far_from_the_target_is_walked_back_within_the_velocity_limits(library):
    """h0 set 0.45 from h(q) on the 9-coordinate Panda, the hand held: with no bound mink asks
    more than the Panda's joint velocity limits in the first step and pink's QP (velocity
    limits on) has no solution; with the default max_correction the first step is within the
    limits and h reaches h0 within 30 steps."""
    lib = LIBRARIES[library]
    model = MODELS[library]()
    limits = pin.buildModelFromUrdf(str(URDF)).velocityLimit  # the URDF's, joints and fingers
    q0 = arm_q(library, model)

    def first_steps(steps, **max_correction):
        task = lib.RepeatabilityTask(MAP, joints=ARM, model=model, **max_correction)
        task.set_target(MAP.h(Q0) + 0.45)
        loop = Loop(library, model, task, q0)
        loop.aim(loop.pose())
        rates = [loop.step() for _ in range(steps)]
        return rates, task.compute_unclipped_error(loop.configuration), loop

    if library == "mink":
        rates, _, _ = first_steps(1, max_correction=None)
        assert np.max(np.abs(rates[0]) / limits) > 5  # measured: 11.8 times (25.7 rad/s)
    else:
        with pytest.raises(pink.exceptions.NoSolutionFound):
            first_steps(1, max_correction=None)
    rates, e, loop = first_steps(30)  # the default, MAX_CORRECTION
    assert np.all(np.abs(rates[0]) <= limits + 1e-9)
    assert np.max(np.abs(rates[0]) / limits) > 0.1  # it moves
    assert abs(e[0]) < 1e-9


# -- two arms, a floating base: the Jacobian's columns ------------------------------------
@pytest.fixture(scope="module")
def two_pandas(tmp_path_factory):
    return two_pandas_urdf(tmp_path_factory.mktemp("two") / "two_pandas.urdf")


def _right_arm_columns(library, model):
    if library == "mink":
        return [model.jnt_dofadr[model.joint(f"right_{n}").id] for n in ARM]
    return [model.joints[model.getJointId(f"right_{n}")].idx_v for n in ARM]


@pytest.mark.parametrize("library", ["mink", "pink"])
def test_two_arms_the_task_on_the_second(library, two_pandas):
    """Two Pandas (18 coordinates), the task on the right arm's joints: Dh sits in the right
    arm's velocity columns, zeros in the left arm's and the fingers', and the whole (s x 18)
    Jacobian is the derivative of compute_error (central differences, 1e-7)."""
    model = MODELS[library](two_pandas)
    assert (model.nq, model.nv) == (18, 18)
    ritz = random_map(1)
    task = LIBRARIES[library].RepeatabilityTask(
        ritz, joints=[f"right_{n}" for n in ARM], model=model, max_correction=None)
    rng = np.random.default_rng(2)
    q = arm_q(library, model, Q0 + rng.uniform(-0.3, 0.3, 7), prefix="right_")
    left = [_qpos(library, model, f"left_{n}") for n in ARM]
    q[left] = Q0 + rng.uniform(-0.3, 0.3, 7)
    cfg = configuration(library, model, q)
    task.set_target_from_configuration(cfg)
    J = task.compute_jacobian(cfg)
    columns = _right_arm_columns(library, model)
    assert J.shape == (2, 18) and columns == list(range(9, 16))
    right = [_qpos(library, model, f"right_{n}") for n in ARM]
    np.testing.assert_array_equal(J[:, columns], ritz.Dh(q[right]))
    np.testing.assert_array_equal(np.delete(J, columns, axis=1), 0.0)

    def error(x):
        cfg.update(x)
        return task.compute_error(cfg)

    np.testing.assert_allclose(J, tangent_difference(library, model, error, q), atol=1e-7)


@pytest.mark.parametrize("library", ["mink", "pink"])
@given(seed=st.integers(0, 2**16))
def test_jacobian_on_a_floating_base_is_the_tangent_derivative(library, seed):
    """A Panda on a free joint (nq = 16, nv = 15): at random configurations (base pose too) the
    task's (s x 15) Jacobian is the derivative of its error along the tangent, Dh in the arm's
    columns idx_v, which differ from its coordinates idx_q."""
    model = _floating(library)
    rng = np.random.default_rng(seed)
    ritz = random_map(seed)
    task = LIBRARIES[library].RepeatabilityTask(ritz, joints=ARM, model=model,
                                                max_correction=None)
    task.set_target(rng.normal(size=2))
    q = arm_q(library, model, Q0 + rng.uniform(-0.4, 0.4, 7))
    base = pin.SE3.Random() if seed % 2 else pin.SE3.Identity()
    position, quaternion = base.translation, pin.Quaternion(base.rotation).coeffs()  # x y z w
    q[:7] = np.r_[position, quaternion[[3, 0, 1, 2]]] if library == "mink" else \
        np.r_[position, quaternion]
    cfg = configuration(library, model, q)
    J = task.compute_jacobian(cfg)

    def error(x):
        cfg.update(x)
        return task.compute_error(cfg)

    assert [j.idx_v - j.idx_q for j in task.joints] == [-1] * 7
    np.testing.assert_allclose(J, tangent_difference(library, model, error, q), atol=1e-7)
    np.testing.assert_array_equal(J[:, :6], 0.0)


@pytest.mark.parametrize("library", ["mink", "pink"])
def test_joints_by_q_index_equal_joints_by_name(library):
    """q indices 7..13 on the floating base are the arm's joints (after the base's 7)."""
    model = _floating(library)
    lib = LIBRARIES[library]
    by_name = lib.RepeatabilityTask(MAP, joints=ARM, model=model)
    by_index = lib.RepeatabilityTask(MAP, joints=list(range(7, 14)), model=model)
    assert by_name.joints == by_index.joints
    assert [j.name for j in by_index.joints] == ARM


# -- targets, repr, the alias -----------------------------------------------------------
@pytest.mark.parametrize("library", ["mink", "pink"])
def test_targets(library):
    """No target until one is set; set_target_from_configuration takes h at the selected joints,
    set_target the s values (shape checked), q0 the map's n joint values."""
    lib = LIBRARIES[library]
    model = MODELS[library]()
    q = arm_q(library, model, Q0 + 0.1)
    cfg = configuration(library, model, q)
    task = lib.RepeatabilityTask(MAP, joints=ARM)  # resolved at the first configuration
    with pytest.raises(ValueError, match="no target h0: call set_target_from_configuration"):
        task.compute_error(cfg)
    task.set_target_from_configuration(cfg)
    np.testing.assert_array_equal(task.h0, MAP.h(Q0 + 0.1))
    np.testing.assert_array_equal(task.compute_error(cfg), [0.0])
    task.set_target([0.3])
    assert task.h0.tolist() == [0.3]
    np.testing.assert_allclose(task.compute_unclipped_error(cfg), MAP.h(Q0 + 0.1) - 0.3)
    with pytest.raises(ValueError, match=r"^h0 must be the map's s = 1 values, got shape \(2,\)"):
        task.set_target([0.3, 0.4])
    with pytest.raises(ValueError, match="^h0 must be finite"):
        task.set_target([np.nan])
    q0_task = lib.RepeatabilityTask(MAP, Q0 + 0.1, joints=ARM, model=model)
    np.testing.assert_array_equal(q0_task.h0, task.map.h(Q0 + 0.1))


@pytest.mark.parametrize("library", ["mink", "pink"])
def test_the_error_is_clipped_to_max_correction_over_gain(library):
    """compute_error is e scaled to |gain e| = max_correction when it is larger, else e."""
    lib = LIBRARIES[library]
    model = MODELS[library]()
    cfg = configuration(library, model, arm_q(library, model))
    task = lib.RepeatabilityTask(random_map(0), joints=ARM, gain=0.5, max_correction=0.1)
    task.set_target_from_configuration(cfg)
    task.set_target(task.h0 + [0.3, -0.4])  # |e| = 0.5, |gain e| = 0.25
    np.testing.assert_allclose(task.compute_error(cfg), [-0.12, 0.16])  # |gain e_c| = 0.1
    task.gain = 0.1  # |gain e| = 0.05 <= 0.1: not clipped
    np.testing.assert_allclose(task.compute_error(cfg), [-0.3, 0.4])


@pytest.mark.parametrize("library", ["mink", "pink"])
def test_repr_and_alias(library):
    """AugmentingMapTask is the same class; the repr states s, the joints, cost and gain."""
    lib = LIBRARIES[library]
    assert lib.AugmentingMapTask is lib.RepeatabilityTask
    assert "former name" in Path(lib.__file__).read_text()  # documented as the alias
    task = lib.RepeatabilityTask(MAP, joints=ARM, cost=2.0, gain=0.5, model=MODELS[library]())
    assert repr(task) == (f"RepeatabilityTask(s=1, joints={ARM}, cost=[2.0], gain=0.5, "
                          f"max_correction={MAX_CORRECTION})")
    unresolved = lib.RepeatabilityTask(MAP, joints=list(range(7)), max_correction=None)
    assert repr(unresolved).startswith("RepeatabilityTask(s=1, joints=[0, 1, 2, 3, 4, 5, 6], ")
    assert repr(unresolved).endswith("max_correction=None)")


# -- refusals -----------------------------------------------------------------------------
@pytest.mark.parametrize("library", ["mink", "pink"])
def test_the_nine_coordinate_panda_without_joints_says_what_to_pass(library):
    """Today's default (the model's joints are the map's) on the 9-coordinate Panda: a
    ValueError that lists the joints and gives the joints= to pass, at construction with a
    model and at the first configuration without one."""
    model = MODELS[library]()
    with pytest.raises(ValueError, match=r"the model has 9 joints \('panda_joint1', .*nq = 9\) "
                       r"and the map is for n = 7: pass joints= .*'panda_joint7'\]") as info:
        LIBRARIES[library].RepeatabilityTask(MAP, model=model)
    assert "panda_finger_joint1" not in str(info.value).split("e.g.")[1]
    task = LIBRARIES[library].RepeatabilityTask(MAP, Q0)  # resolved at the configuration
    with pytest.raises(ValueError, match="the model has 9 joints"):
        task.compute_jacobian(configuration(library, model, arm_q(library, model)))


BAD_JOINTS = [
    (["panda_joint1"] * 7, r"^joints must select 7 different joints, got 'panda_joint1' twice"),
    (ARM[:6], r"^joints must select the map's n = 7 joints, got 6"),
    (ARM + FINGERS, r"^joints must select the map's n = 7 joints, got 9"),
    (ARM[:6] + ["wrist"], r"^joints must name joints of the model: it has no joint 'wrist'; "
                          r"its joints are .*'panda_joint1'"),
    ("panda_joint1", r"^joints must be a list of the map's n = 7 joint names or of their q "
                     r"indices, got 'panda_joint1'"),
    (ARM[:6] + [7], r"^joints must be a list of the map's n = 7 joint names or of their q"),
    ([0, 1, 2, 3, 4, 5, True], r"^joints must be a list of the map's n = 7"),
    ([], r"^joints must be a list"),
    (list(range(10, 17)), r"^joints must be q indices in \[0, nq = 16\), got 16"),
    (["root_joint"] + ARM[1:], r"^joints must be 1-DOF revolute or prismatic joints .*: "
                               r"'root_joint' is a free joint \(7 coordinates, 6 velocities\)"),
    (list(range(3, 10)), r"^joints must be 1-DOF revolute or prismatic joints .*: q\[3\] belongs "
                         r"to 'root_joint', which is a free joint \(7 coordinates"),
]


@pytest.mark.parametrize("library", ["mink", "pink"])
@pytest.mark.parametrize("joints, message", BAD_JOINTS)
def test_bad_joints_are_refused_with_what_to_change(library, joints, message):
    with pytest.raises(ValueError, match=message):
        LIBRARIES[library].RepeatabilityTask(MAP, joints=joints, model=_floating(library))


@pytest.mark.parametrize("library", ["mink", "pink"])
def test_other_bad_arguments(library):
    """max_correction, model, q0 and ritz_map: each a ValueError saying what to pass."""
    lib = LIBRARIES[library]
    with pytest.raises(ValueError, match=r"^max_correction must be a positive number .* or "
                                         r"None for no bound, got 0"):
        lib.RepeatabilityTask(MAP, max_correction=0)
    with pytest.raises(ValueError, match="^max_correction must be"):
        lib.RepeatabilityTask(MAP, max_correction=float("inf"))
    with pytest.raises(ValueError, match=r"^model must be a (mujoco\.MjModel|pinocchio\.Model)"):
        lib.RepeatabilityTask(MAP, model="panda")
    with pytest.raises(ValueError, match=r"^q0 must be the map's n = 7 joint values \(for a "
                                         r"whole configuration use set_target_from_config"):
        lib.RepeatabilityTask(MAP, np.r_[Q0, FINGERS_AT], joints=ARM)
    with pytest.raises(ValueError, match="^ritz_map must be an AugmentingMap"):
        lib.RepeatabilityTask("map.json")


def test_mujoco_ball_joint_is_refused_by_kind():
    """A ball joint among the model's joints (default selection) is named with its kind."""
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint name="wrist" type="ball"/><geom size="0.1"/>'
        '<body><joint name="hinge"/><geom size="0.1"/></body></body></worldbody></mujoco>')
    one = AugmentingMap(Linear(2), [1.0, 1.0])
    with pytest.raises(ValueError, match=r"'wrist' is a ball joint \(4 coordinates, 3 "
                                         r"velocities\)"):
        ik_mink.RepeatabilityTask(one, model=model)


# -- the docs' snippet ------------------------------------------------------------------
def test_the_docs_snippet_runs_and_prints_what_the_page_says(capsys):
    """docs/peers.md, "Using the task in your own model": its snippet runs (it fits the map,
    about 4 s) and prints the line the page quotes."""
    page = (Path(__file__).resolve().parents[1] / "docs" / "peers.md").read_text()
    section = page.split("## Using the task in your own model", 1)[1]
    snippet = section.split("```python\n", 1)[1].split("```", 1)[0]
    exec(compile(snippet, "docs/peers.md", "exec"), {"__name__": "snippet"})
    printed = capsys.readouterr().out.strip()
    assert printed.startswith("steps at the 20-QP limit: 0 of 1000; arm drift after one circle")
    quoted = " ".join(section.split("It prints `", 1)[1].split("`", 1)[0].split())
    assert " ".join(printed.split()) == quoted
