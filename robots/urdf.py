"""Any serial arm from a URDF file, through Pinocchio (the ``robots`` extra: PyPI ``pin``).

Loading reads the kinematic tree and the inertias only (``pinocchio.buildModelFromUrdf``): no
meshes, no code. Every quantity of the Manipulator interface comes from Pinocchio's analytic
algorithms, one configuration at a time in a Python loop over the batch (about 30 us per
configuration and call for the Panda; see the README for measured figures).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .base import TREE, OneAtATime
from .extras import require_extra
from .validation import finite_array, read_bounded

TASKS = ("position", "pose")

SERIES_ANGLE = 1e-2  # below this rotation angle (rad) d/dt Jlog3 is the series jlog3_rate


def task_rows(task: str, axes, n: int) -> tuple[np.ndarray, int]:
    """(the position coordinates the task keeps, m) of a frame task on an arm of n joints:
    ``axes`` (default all three) for ``"position"``, the pose's six for ``"pose"``; a
    ValueError says what to change."""
    rows = np.arange(3) if axes is None else np.asarray(axes, dtype=int)
    if task == "pose" and axes is not None:
        raise ValueError("axes selects position coordinates; use it with task='position'")
    if rows.ndim != 1 or rows.size == 0 or len(set(rows.tolist())) != rows.size \
            or not np.all((rows >= 0) & (rows < 3)):
        raise ValueError(f"axes must be distinct coordinates among 0, 1, 2, got {axes!r}")
    m = rows.size if task == "position" else 6
    if m > n:
        raise ValueError(f"task {task!r} has m = {m} coordinates but the arm has only n = {n} "
                         f"joints; use task='position' or a longer chain")
    return rows, m


def _hat(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _jlog3_c(t2: float) -> float:
    """c(theta) of Jlog3 = I + [phi]x / 2 + c [phi]x^2 as a series in t2 = theta^2."""
    return 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0 + t2**3 / 1209600.0


def jlog3(phi) -> np.ndarray:
    """Jlog3(phi) = I + [phi]x / 2 + c(theta) [phi]x^2 by the series of c, for small theta = |phi|
    (below 1e-2 rad, where Pinocchio's closed form loses digits: 6e-11 off at 1e-3 rad).

    >>> bool(np.allclose(jlog3(np.zeros(3)), np.eye(3)))
    True
    """
    phi = np.asarray(phi, dtype=float)
    P = _hat(phi)
    return np.eye(3) + P / 2.0 + _jlog3_c(float(phi @ phi)) * (P @ P)


def jlog3_rate(phi, phid) -> np.ndarray:
    """d/dt Jlog3(phi) for a small rotation vector phi moving at phid (series in theta = |phi|).

    With Jlog3(phi) = I + [phi]x / 2 + c(theta) [phi]x^2 and
    c = 1/theta^2 - (1 + cos theta) / (2 theta sin theta) = 1/12 + theta^2/720 + theta^4/30240 + ..

    .. math:: \\dot J = [\\dot\\phi]_\\times / 2 + c\\,([\\dot\\phi]_\\times [\\phi]_\\times
              + [\\phi]_\\times [\\dot\\phi]_\\times) + \\frac{c'(\\theta)}{\\theta}
              (\\phi \\cdot \\dot\\phi) [\\phi]_\\times^2,

    c'/theta = 1/360 + theta^2/7560 + theta^4/201600; the truncation error is O(theta^6), below
    1e-14 relative at theta = 1e-2 rad.

    >>> bool(np.allclose(jlog3_rate(np.zeros(3), np.array([0.0, 0.0, 2.0])), _hat([0, 0, 1.0])))
    True
    """
    phi, phid = np.asarray(phi, dtype=float), np.asarray(phid, dtype=float)
    t2 = float(phi @ phi)
    c, dc = _jlog3_c(t2), 1.0 / 360.0 + t2 / 7560.0 + t2 * t2 / 201600.0
    P, Pd = _hat(phi), _hat(phid)
    return Pd / 2.0 + c * (Pd @ P + P @ Pd) + dc * float(phi @ phid) * (P @ P)


_PIN: list = []


def _pin():
    """The pinocchio module (imported once), or MissingExtra naming the robots extra."""
    if not _PIN:
        _PIN.append(require_extra("robots", "pinocchio"))
    return _PIN[0]


class UrdfArm(OneAtATime):
    """A serial arm read from ``urdf``, with the task of the frame ``ee_frame``.

    * ``task="position"``: y = p(q), the frame's origin in the world frame (m = 3), or the
      coordinates ``axes`` of it (e.g. ``axes=(0, 1)`` for a planar arm in the x-y plane).
    * ``task="pose"``: y = (p(q), phi(q)) (m = 6), position first, then the orientation error

      .. math:: \\phi(q) = \\log_3\\big(R_{ref}^T R(q)\\big),

      the rotation vector of the frame's rotation R(q) relative to ``R_ref``, the frame's rotation
      at ``q_ref`` (default: the middle of the joint limits). It is smooth while the relative
      rotation angle stays below pi; its Jacobian is J_phi = Jlog3(R_ref^T R) J_omega, J_omega
      the angular part of the frame Jacobian in the frame's own (local) coordinates.

    ``locked_joints`` (names) are fixed at ``locked_values`` (default: 0, or the lower limit if 0
    is outside it), e.g. the Panda's fingers. Every remaining joint must have one coordinate
    (revolute or prismatic with limits; lock a continuous or floating joint). ``gravity`` is the
    world gravity vector (default (0, 0, -9.81)). ``armature`` (n values, default none) adds
    rotor inertias J_m G^2 to the diagonal of M (Pinocchio's ``model.armature``; URDF has no
    field for them).

    Inertia, gravity and Coriolis terms are Pinocchio's (``crba``, ``computeGeneralizedGravity``,
    ``nonLinearEffects``); J'q' is the frame's classical acceleration at zero joint
    acceleration, and for the orientation rows Hlog3(R_rel, omega) omega + Jlog3(R_rel) omega'
    (Pinocchio's derivative of Jlog3 along the motion): exact. Below ``SERIES_ANGLE`` = 1e-2 rad,
    where Pinocchio's closed forms lose digits (Hlog3 by up to 47 %), Jlog3 and its derivative
    are the series :func:`jlog3` and :func:`jlog3_rate`. ``jacobian_derivative``
    and ``inertia_derivative`` (dJ/dq, dM/dq) are central differences of the analytic J and M
    (relative error about 1e-9).

    >>> from ikgym.robots.presets import shipped_urdf
    >>> arm = UrdfArm(shipped_urdf("ur_description/urdf/ur5_joint_limited_robot.urdf"), "tool0")
    >>> arm.n, arm.m, arm.s, arm.jacobian(np.zeros(6)).shape
    (6, 3, 3, (3, 6))
    """

    def __init__(self, urdf, ee_frame: str, task: str = "position", *, locked_joints=(),
                 locked_values=None, axes=None, q_ref=None, gravity=(0.0, 0.0, -9.81),
                 armature=None):
        pin = _pin()
        path = Path(urdf)
        if not path.exists():
            raise ValueError(f"URDF file {str(path)!r} does not exist; pass the path of a .urdf "
                             f"file (robots.presets lists the shipped ones)")
        urdf_text(path)  # bounded, no DTD or entities, before any XML parser sees it
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as err:
            raise ValueError(f"cannot read URDF {str(path)!r}: {err}") from None
        model, locked_q = self._lock(pin, model, tuple(locked_joints), locked_values)
        self.urdf, self.ee_frame, self.task = str(path), ee_frame, task
        #: names and positions of the locked joints
        self.locked_joints, self.locked_values = tuple(locked_joints), locked_q
        bad = [name for j, name in zip(model.joints[1:], model.names[1:], strict=True)
               if j.nq != 1 or j.nv != 1]
        if bad:
            raise ValueError(f"joints {', '.join(bad)} have more than one coordinate "
                             f"(continuous, planar or floating); lock them with locked_joints")
        if not model.existFrame(ee_frame):
            frames = ", ".join(f.name for f in model.frames if f.name != "universe")
            raise ValueError(f"unknown frame {ee_frame!r} in {path.name}; choose one of {frames}")
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; choose one of {', '.join(TASKS)}")
        g = finite_array(gravity, "gravity", 3)
        if g.shape != (3,):
            raise ValueError(f"gravity must be 3 numbers, got {gravity!r}")
        model.gravity.linear = g
        self.gravity_vector = g.copy()
        self.armature = np.zeros(model.nv) if armature is None else finite_array(
            armature, "armature", model.nv).copy()
        if self.armature.shape != (model.nv,) or np.any(self.armature < 0):
            raise ValueError(f"armature must be {model.nv} non-negative numbers, got {armature!r}")
        model.armature = self.armature.copy()
        self._model, self._data, self._frame = model, model.createData(), model.getFrameId(ee_frame)
        self._zero = np.zeros(model.nv)
        self.joint_names = tuple(model.names[1:])
        self.n = model.nv
        self._rows, self.m = task_rows(task, axes, self.n)
        lo, hi = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
            raise ValueError(f"{path.name} gives no finite joint limits for every joint")
        self.joint_limits = (lo, hi)
        q_ref = (lo + hi) / 2 if q_ref is None else self._q(q_ref, "q_ref")
        self.q_ref = np.asarray(q_ref, dtype=float)
        self._R_ref = self._placement(self.q_ref).rotation.copy()
        M = pin.crba(model, self._data, self.q_ref)
        self._full_M = bool(np.allclose(M, M.T, rtol=0, atol=1e-14 * np.abs(M).max()))

    @staticmethod
    def _lock(pin, model, names, values):
        if not names:
            return model, ()
        unknown = [n for n in names if not model.existJointName(n)]
        if unknown:
            joints = ", ".join(model.names[1:])
            raise ValueError(f"unknown joint(s) {', '.join(unknown)}; choose among {joints}")
        ids = [model.getJointId(n) for n in names]
        q = pin.neutral(model)
        lo, hi = model.lowerPositionLimit, model.upperPositionLimit
        for k, j in enumerate(ids):
            i = model.joints[j].idx_q
            if values is not None:
                q[i] = float(np.asarray(values, dtype=float).reshape(-1)[k])
            elif not lo[i] <= q[i] <= hi[i]:
                q[i] = lo[i]
        locked = tuple(float(q[model.joints[j].idx_q]) for j in ids)
        return pin.buildReducedModel(model, ids, q), locked

    def __repr__(self) -> str:
        return f"UrdfArm({Path(self.urdf).name!r}, {self.ee_frame!r}, task={self.task!r})"

    def compiled_model(self) -> tuple[int, tuple]:
        """(kind, parameters) for the compiled inner loops (:func:`~ikgym.robots.tree.tree_model`,
        :func:`~ikgym.robots.tree.tree_dynamics`, kind 2): the task header and the per-joint rows
        of :func:`~ikgym.robots.tree.tree_parameters`, read once from the Pinocchio model.

        >>> from ikgym.robots import ur5
        >>> kind, (header, joints, _, _) = ur5().compiled_model()
        >>> kind, header.shape, joints.shape
        (2, (30,), (6, 28))
        """
        if getattr(self, "_compiled", None) is None:
            from .tree import tree_parameters

            P1, P2 = tree_parameters(self._model, self._frame, self.task, self._rows,
                                     self._R_ref)
            self._compiled = (P1, P2, np.zeros((1, 1)), np.zeros((1, 1)))
        return TREE, self._compiled

    #: key of the env scenarios (``ikgym.envs.tasks``) for this arm, set by the presets
    scenario: str | None = None

    def joint_positions(self, q) -> np.ndarray:
        """The joint origins and the task frame's origin in the world, ``(..., n + 1, 3)``
        (what the envs' renderer draws: the x-y top view).

        >>> from ikgym.robots import ur5
        >>> ur5().joint_positions(np.zeros(6)).shape
        (7, 3)
        """
        pin, model, data = _pin(), self._model, self._data

        def one(x):
            pin.framesForwardKinematics(model, data, x)
            return np.array([data.oMi[j].translation for j in range(1, model.njoints)]
                            + [data.oMf[self._frame].translation])

        return self._each(self._q(q), one, (self.n + 1, 3))

    def reaches(self, y) -> bool:
        """A necessary condition: the task position is no farther from the first joint than the
        chain's length (the sum of the distances between successive joint and frame origins);
        orientation entries are not checked.

        >>> from ikgym.robots import ur5
        >>> arm = ur5()
        >>> arm.reaches(arm.forward(np.zeros(6))), arm.reaches([5.0, 0.0, 0.0])
        (True, False)
        """
        y = finite_array(y, "y", self.m)
        pin = _pin()
        data = self._data
        pin.framesForwardKinematics(self._model, data, self.q_ref)
        origins = [data.oMi[j].translation for j in range(1, self._model.njoints)]
        origins.append(data.oMf[self._frame].translation)
        length = sum(np.linalg.norm(b - a) for a, b in zip(origins, origins[1:], strict=False))
        p = np.zeros(3)
        p[self._rows if self.task == "position" else np.arange(3)] = y[: self._rows.size]
        base = origins[0].copy()
        if self.task == "position" and self._rows.size < 3:
            base[np.setdiff1d(np.arange(3), self._rows)] = 0.0
        return bool(np.linalg.norm(p - base) <= length)

    # -- one configuration ------------------------------------------------------------------------
    def _placement(self, q):
        pin = _pin()
        pin.framesForwardKinematics(self._model, self._data, q)
        return self._data.oMf[self._frame]

    def _task_rows(self, oMf, J6, R_rel=None):
        """y and J of the task from the frame's placement and its LOCAL Jacobian (6 x n)."""
        pin = _pin()
        R = oMf.rotation
        if self.task == "position":
            if self._rows.size == 3:
                return oMf.translation.copy(), R @ J6[:3]
            return oMf.translation[self._rows], (R @ J6[:3])[self._rows]
        R_rel = self._R_ref.T @ R if R_rel is None else R_rel
        y, J = np.empty(6), np.empty((6, self.n))
        y[:3], y[3:] = oMf.translation, pin.log3(R_rel)
        J[:3], J[3:] = R @ J6[:3], self._jlog3(y[3:], R_rel) @ J6[3:]  # LOCAL_WORLD_ALIGNED p
        return y, J

    @staticmethod
    def _jlog3(phi, R_rel) -> np.ndarray:
        """Jlog3 at phi = log3(R_rel): Pinocchio's, or its series below ``SERIES_ANGLE``."""
        return jlog3(phi) if float(phi @ phi) < SERIES_ANGLE**2 else _pin().Jlog3(R_rel)

    def _one_jacobian(self, q):
        pin = _pin()
        pin.computeJointJacobians(self._model, self._data, q)  # also the joint placements
        oMf = pin.updateFramePlacement(self._model, self._data, self._frame)
        return self._task_rows(oMf, pin.getFrameJacobian(self._model, self._data, self._frame,
                                                         pin.LOCAL))

    def _one_terms(self, q, qd):
        pin, model, data = _pin(), self._model, self._data
        pin.computeAllTerms(model, data, q, self._zero if qd is None else qd)
        oMf = pin.updateFramePlacement(model, data, self._frame)
        J6 = pin.getFrameJacobian(model, data, self._frame, pin.LOCAL)
        R_rel = None if self.task == "position" else self._R_ref.T @ oMf.rotation
        y, J = self._task_rows(oMf, J6, R_rel)
        M = self._symmetric(data.M)
        if qd is None:
            return y, J, M, None, None
        acc = pin.getFrameClassicalAcceleration(model, data, self._frame, pin.LOCAL)
        linear = oMf.rotation @ acc.linear  # d^2 p / dt^2 at zero joint acceleration
        if self.task == "position":
            return y, J, M, linear[self._rows], data.nle.copy()
        omega = J6[3:] @ qd  # d/dt (Jlog3(R_rel) omega) = Hlog3(R_rel, omega) omega + Jlog3 omega'
        Jdot_qd = np.empty(6)
        Jdot_qd[:3] = linear
        phi, Jlog = y[3:], self._jlog3(y[3:], R_rel)
        if float(phi @ phi) >= SERIES_ANGLE**2:
            bend = pin.Hlog3(R_rel, omega) @ omega
        else:  # Hlog3 loses digits as the angle goes to 0 (42-47 % off below 1e-4 rad)
            bend = jlog3_rate(phi, Jlog @ omega) @ omega
        Jdot_qd[3:] = bend + Jlog @ acc.angular
        return y, J, M, Jdot_qd, data.nle.copy()

    def _symmetric(self, M):
        """Pinocchio's M (older versions fill the upper triangle only)."""
        return M.copy() if self._full_M else np.triu(M) + np.triu(M, 1).T

    def _inertia_one(self, q):
        return self._symmetric(_pin().crba(self._model, self._data, q))

    def _forward(self, q):
        return self._each(q, lambda x: self._task_rows(self._placement(x),
                                                       np.zeros((6, self.n)))[0], (self.m,))

    def _gravity(self, q):
        pin = _pin()
        return self._each(q, lambda x: pin.computeGeneralizedGravity(self._model, self._data, x),
                          (self.n,))

    def _coriolis(self, q, qd):
        pin = _pin()
        flat_q, flat_v = np.broadcast_arrays(q, qd)
        both = np.concatenate([flat_q, flat_v], axis=-1)

        def one(x):
            a, v = x[: self.n], x[self.n:]
            return (pin.nonLinearEffects(self._model, self._data, a, v)
                    - pin.computeGeneralizedGravity(self._model, self._data, a))

        flat = both.reshape(-1, 2 * self.n)
        out = np.array([one(x) for x in flat]).reshape(both.shape[:-1] + (self.n,))
        return out


def planar_urdf(lengths=(1.0, 1.0, 1.0), masses=(1.0, 1.0, 1.0), name: str = "planar") -> str:
    """URDF text of :class:`~ikgym.robots.PlanarArm`: uniform rods along x in the x-y plane,
    joints about z, each rod's centre of mass at its middle with inertia m l^2 / 12 about it
    (use ``gravity=(0, -g, 0)`` for the PlanarArm's gravity along -y, and ``axes=(0, 1)``)."""
    links, joints, parent, offset = [], [], "base", 0.0
    links.append('  <link name="base"/>')
    for i, (length, mass) in enumerate(zip(lengths, masses, strict=True), start=1):
        rod = mass * length**2 / 12.0
        links.append(
            f'  <link name="link{i}"><inertial><origin xyz="{length / 2!r} 0 0"/>'
            f'<mass value="{mass!r}"/><inertia ixx="{rod * 1e-3!r}" ixy="0" ixz="0" '
            f'iyy="{rod!r}" iyz="0" izz="{rod!r}"/></inertial></link>')
        joints.append(
            f'  <joint name="joint{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="link{i}"/><origin xyz="{offset!r} 0 0"/><axis xyz="0 0 1"/>'
            f'<limit lower="-3.14159" upper="3.14159" effort="100" velocity="10"/></joint>')
        parent, offset = f"link{i}", float(length)
    links.append('  <link name="tip"/>')
    joints.append(f'  <joint name="tip_joint" type="fixed"><parent link="{parent}"/>'
                  f'<child link="tip"/><origin xyz="{offset!r} 0 0"/></joint>')
    return "\n".join([f'<?xml version="1.0"?>\n<robot name="{name}">', *links, *joints,
                      "</robot>"]) + "\n"


#: a URDF is a few kB to a few MB (meshes are separate files)
MAX_URDF_BYTES = 1 << 24


def urdf_text(path) -> str:
    """The text of the URDF file ``path``, checked before any XML parser reads it: a regular
    file of at most 16 MiB, UTF-8, with no DOCTYPE (so no entity declarations: neither
    expansion bombs nor external entities reach a parser); ValueError naming the file otherwise.
    """
    where = f"URDF {str(path)!r}"
    data = read_bounded(path, MAX_URDF_BYTES, where)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{where} is not UTF-8 text") from None
    if "<!DOCTYPE" in text.upper() or "<!ENTITY" in text.upper():
        raise ValueError(f"{where} declares a DOCTYPE or entities; URDF needs neither, remove "
                         f"them")
    return text


def without_geometry(urdf, fixed=()) -> str:
    """The URDF text of ``urdf`` (a path) without its visual and collision elements, with the
    compiler options under which MuJoCo keeps every body and the inertias as written
    (``mujoco.MjModel.from_xml_string`` reads it: no mesh paths to resolve). The joints named in
    ``fixed`` become fixed joints at their zero position (UrdfArm's default locked value)."""
    import xml.etree.ElementTree as ET

    root = ET.fromstring(urdf_text(urdf))
    for joint in root.iter("joint"):
        if joint.get("name") in fixed:
            joint.set("type", "fixed")
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    options = ET.SubElement(root, "mujoco")
    ET.SubElement(options, "compiler", fusestatic="false", balanceinertia="false",
                  discardvisual="true")
    return ET.tostring(root, encoding="unicode")


def akb_puma_urdf() -> str:
    """URDF text of joints 1-4 of the PUMA 560 from the AKB link table (``robots.akb``), wrist
    joints 5 and 6 fixed at 0; give ``armature=robots.akb.AKB_MOTOR`` for the motor inertias.

    Modified DH: T_(i-1, i) = RotX(alpha) TransX(a) RotZ(theta) TransZ(d) = Trans(a, -d sin alpha,
    d cos alpha) RotX(alpha) RotZ(theta): the joint origin, then a rotation about z. The frame
    ``link4``'s origin is the wrist centre, whose (x, y) is the paper's printed k(q)[:2].
    """
    from .akb import AKB_A, AKB_ALPHA, AKB_COM, AKB_D, AKB_INERTIA, AKB_MASS

    parts = ['<?xml version="1.0"?>\n<robot name="puma560_akb">', '  <link name="base"/>']
    parent = "base"
    for i in range(6):
        alpha, a, d = AKB_ALPHA[i], AKB_A[i], AKB_D[i]
        (ix, iy, iz), com = AKB_INERTIA[i], AKB_COM[i]
        if i == 0:  # link 1 only turns about its z axis: the table gives Izz alone; Ixx = Iyy =
            ix = iy = iz / 2  # Izz / 2 (a physical inertia, as MuJoCo requires) change nothing
        parts.append(
            f'  <link name="link{i + 1}"><inertial><origin xyz="{com[0]} {com[1]} {com[2]}"/>'
            f'<mass value="{max(AKB_MASS[i], 1e-12)}"/><inertia ixx="{ix}" ixy="0" ixz="0" '
            f'iyy="{iy}" iyz="0" izz="{iz}"/></inertial></link>')
        kind = "revolute" if i < 4 else "fixed"
        limit = '<limit lower="-3.14159" upper="3.14159" effort="100" velocity="10"/>' \
            if i < 4 else ""
        parts.append(
            f'  <joint name="joint{i + 1}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="link{i + 1}"/><origin xyz="{a} {-d * np.sin(alpha)} '
            f'{d * np.cos(alpha)}" rpy="{alpha} 0 0"/><axis xyz="0 0 1"/>{limit}</joint>')
        parent = f"link{i + 1}"
    return "\n".join([*parts, "</robot>"]) + "\n"
