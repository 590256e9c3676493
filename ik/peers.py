"""The field's differential-IK solvers as controllers: one QP per step, the library's own.

mink (on MuJoCo) and pink (on Pinocchio) solve, at each control step of ``dt`` seconds,

.. math:: \\min_{\\Delta q}\\; \\tfrac12 \\|J_f \\Delta q + \\alpha e_f\\|^2_{W_f}
          + \\tfrac12 \\|\\Delta q - (q_{ref} - q)\\|^2_{W_p} + \\tfrac{\\mu}{2} \\|\\Delta q\\|^2
          \\quad \\text{s.t. joint limits},\\qquad \\dot q = \\Delta q / dt,

a frame task on the end effector (toward the reference y_d(t + dt)) plus a posture task toward
q_ref; ``ritz_map`` replaces the posture task by the equality constraint
Dh(q) Delta q = -(h(q) - h(q0)) (:class:`ikgym.ik.mink.RepeatabilityTask`), which keeps h at h(q0)
like the extended Jacobian, with the joint limits still on.

Each library's settings are those of its documented 7-DOF arm example (mink: ``arm_iiwa.py``;
pink: ``arm_panda.py``), with the QP solver daqp for both (:data:`SETTINGS`). The task is the
robot's own (ikgym's y = k(q)): a URDF arm's frame position (or pose: position and the rotation
vector relative to the frame's rotation at ``q_ref``); the planar 3R through the URDF of the same
rods (:func:`ikgym.robots.urdf.planar_urdf`). Not the PUMA: see :func:`urdf_twin`.

:meth:`PeerIK.right_inverse` is the solver's effective right inverse at q: its response to a
task velocity v, one column per task coordinate, minus its response to v = 0 (the posture task's
or the constraint's own motion), so that q' = J#_eff v + q'_0 near q.
"""

from __future__ import annotations

import tempfile
from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ..fitting import AugmentingMap
from ..robots import Manipulator, PlanarArm, Puma560, UrdfArm, make_robot
from ..robots.urdf import planar_urdf
from ..robots.validation import finite_rows, non_negative, positive, shown

#: what each library's documented arm example sets (frame task lm_damping, posture cost, the
#: solver's Tikhonov damping, a damping task), with daqp as the QP solver of both
SETTINGS: dict[str, dict[str, Any]] = {
    "mink": {"position_cost": 1.0, "orientation_cost": 1.0, "lm_damping": 1.0,
             "posture_cost": 1e-2, "damping": 1e-3, "solver": "daqp",
             "limits": "ConfigurationLimit (mink's default)"},
    "pink": {"position_cost": 1.0, "orientation_cost": 1.0, "lm_damping": 1.0,
             "posture_cost": 1e-3, "damping_task_cost": 1e-3, "damping": 1e-12,
             "solver": "daqp", "limits": "configuration and velocity limits (pink's default)"},
}
#: task-coordinate step of the right-inverse probe (the QP is linear in it between active sets)
PROBE_STEP = 1e-6


class PeerFailure(RuntimeError):
    """The solver gave no step (QP infeasible, limits violated, a non-finite velocity)."""


@lru_cache(maxsize=8)
def _written(name: str, text: str) -> str:
    """A URDF text written once per process to a temporary file (MuJoCo and Pinocchio read
    paths)."""
    path = Path(tempfile.mkdtemp(prefix="ikgym-")) / f"{name}.urdf"
    path.write_text(text)
    return str(path)


def urdf_twin(robot: Manipulator) -> tuple[UrdfArm, np.ndarray]:
    """The URDF arm whose frame carries ``robot``'s task and the frame's position axes in it:
    a URDF arm itself (its position axes must be all three, or it must be planar about z), or
    the planar 3R's rods.

    Both libraries weight a frame task's position error in the frame's own axes, so a task on
    some world coordinates of a frame is the frame task only when those axes stay aligned with
    the world's: the planar arm (frame z = world z). The PUMA's task (the wrist centre's world
    x, y and q4) is not a frame task of mink or pink: it is refused."""
    if isinstance(robot, UrdfArm):
        axes = np.arange(3) if robot.task == "pose" else np.asarray(robot._rows)
        return robot, axes
    if isinstance(robot, PlanarArm) and robot.n == 3:
        path = _written("planar3r", planar_urdf(tuple(map(float, robot.lengths)),
                                               tuple(map(float, robot.masses))))
        return UrdfArm(path, "tip", axes=(0, 1)), np.arange(2)
    if isinstance(robot, Puma560):
        raise ValueError("the PUMA's task (wrist-centre x, y in the world and q4) is no frame "
                         "task of mink or pink (they weight position errors in the frame's own "
                         "axes); use the planar 3R or a URDF arm")
    raise ValueError(f"mink and pink need a URDF arm or the planar 3R, not {robot!r}")


#: the default bound on ``|gain e|`` per step, in the map's units (:class:`RepeatabilityTerms`)
MAX_CORRECTION = 0.02


@dataclass(frozen=True)
class ModelJoint:
    """One joint of a mink (MuJoCo) or pink (Pinocchio) model as the task sees it: its ``kind``
    ("revolute", "prismatic", or what else it is: "free", "ball", ...), its configuration
    coordinates q[idx_q : idx_q + nq] and its velocity columns v[idx_v : idx_v + nv]."""

    name: str
    kind: str
    idx_q: int
    nq: int
    idx_v: int
    nv: int

    @property
    def label(self) -> str:
        return shown(self.name) if self.name else "an unnamed joint"

    def refusal(self) -> str | None:
        """What the joint is, if it cannot carry one of the map's coordinates (None: it can)."""
        if self.kind in ("revolute", "prismatic") and self.nq == self.nv == 1:
            return None
        return f"a {self.kind} joint ({self.nq} coordinates, {self.nv} velocities)"


def _listed(joints, most: int = 12) -> str:
    names = [j.label for j in joints]
    return ", ".join(names[:most] + (["..."] if len(names) > most else []))


def joint_selection(selection, n: int) -> tuple | None:
    """``selection`` checked for what it can be without a model: None, or n different joint
    names, or n different q indices (ints)."""
    if selection is None:
        return None
    items = tuple(selection) if isinstance(selection, (list, tuple, np.ndarray)) else ()
    names = all(isinstance(x, str) for x in items)
    indices = all(isinstance(x, (int, np.integer)) and not isinstance(x, bool) for x in items)
    if not items or not (names or indices):
        raise ValueError(f"joints must be a list of the map's n = {n} joint names or of their "
                         f"q indices, got {shown(selection)}")
    if len(items) != n:
        raise ValueError(f"joints must select the map's n = {n} joints, got {len(items)}: "
                         f"{shown(list(items))}")
    repeated = next((x for i, x in enumerate(items) if x in items[:i]), None)
    if repeated is not None:
        raise ValueError(f"joints must select {n} different joints, got {shown(repeated)} twice")
    return items if names else tuple(map(int, items))


def select_joints(joints, nq: int, selection, n: int) -> tuple[ModelJoint, ...]:
    """The n joints of a model (``joints``: its ModelJoints, ``nq``: its number of coordinates)
    whose coordinates are the map's q, in the map's order. ``selection``: None (the model's
    joints, which must be exactly n), n joint names, or n indices into q. A ValueError says
    what to pass instead.

    >>> arm = [ModelJoint(f"j{i}", "revolute", i, 1, i, 1) for i in range(3)]
    >>> [j.name for j in select_joints(arm, 3, [2, 0], 2)]
    ['j2', 'j0']
    """
    selection = joint_selection(selection, n)
    if selection is None:
        if len(joints) != n:
            simple = [j.label for j in joints if j.refusal() is None][:n]
            raise ValueError(f"the model has {len(joints)} joints ({_listed(joints)}; nq = "
                             f"{nq}) and the map is for n = {n}: pass joints= the map's {n} "
                             f"joint names or q indices in the map's order, e.g. joints=["
                             f"{', '.join(simple)}]")
        chosen, where = tuple(joints), [""] * n
    elif isinstance(selection[0], str):
        by_name = {j.name: j for j in joints if j.name}
        missing = next((x for x in selection if x not in by_name), None)
        if missing is not None:
            raise ValueError(f"joints must name joints of the model: it has no joint "
                             f"{shown(missing)}; its joints are {_listed(joints)}")
        chosen, where = tuple(by_name[x] for x in selection), [""] * n
    else:
        outside = next((i for i in selection if not 0 <= i < nq), None)
        if outside is not None:
            raise ValueError(f"joints must be q indices in [0, nq = {nq}), got {outside}")
        owners = [next((j for j in joints if j.idx_q <= i < j.idx_q + j.nq), None)
                  for i in selection]
        if None in owners:
            i = selection[owners.index(None)]
            raise ValueError(f"joints must be q indices of joints; q[{i}] is no joint's")
        chosen = tuple(j for j in owners if j is not None)  # every one, as checked above
        where = [f"q[{i}] belongs to {j.label}, which is"
                 for i, j in zip(selection, chosen, strict=True)]
    for joint, at in zip(chosen, where, strict=True):
        if joint.refusal() is not None:
            raise ValueError(f"joints must be 1-DOF revolute or prismatic joints (the map's q "
                             f"are their angles or lengths): {at or joint.label + ' is'} "
                             f"{joint.refusal()}")
    return chosen


class RepeatabilityTerms:
    """h(q_a) = h0, the fitted augmenting map held at a target on the joints a that carry it:
    the terms of both libraries' ``RepeatabilityTask`` (:mod:`ikgym.ik.mink`,
    :mod:`ikgym.ik.pink`), which mix this class into their ``Task``:

    .. math:: e(q) = h(q_a) - h_0, \\qquad J(q) = Dh(q_a)\\, S_a,

    q_a the map's n coordinates of the configuration (q at the selected joints' coordinates
    idx_q), S_a the (n x nv) selection that places Dh (s x n) in their velocity columns idx_v
    (zeros in the others: the fingers, the other arm, a floating base).

    ``joints``: which joints carry the map (see :func:`select_joints`): None (the model's joints
    must be exactly the map's n), n joint names of the model, or n indices into q. ``model``:
    the model to resolve them in now (else the first configuration's); ``q0``: the map's n joint
    values with h0 = h(q0), or None to set the target later (:meth:`set_target`,
    :meth:`set_target_from_configuration`).

    ``gain`` is the library's task gain alpha in [0, 1]: the fraction of the error the step
    removes, Dh Delta q = -alpha e (1: dead-beat). It is NOT ``RepeatableIK.gain``, a feedback
    rate gamma in 1/s (there on the task error): per step of dt a rate gamma removes
    1 - exp(-gamma dt) of an error, so alpha ~= gamma dt for small gamma dt (gamma = 0.5 /s at
    dt = 0.05 s: alpha ~= 0.025).

    ``max_correction`` bounds the correction one step asks for: :meth:`compute_error` returns
    e scaled to ``|gain e| <= max_correction`` (in the map's units; None: no bound), so a start
    far from h0 is walked back at most that much a step instead of in one jump the joint
    velocity limits cannot give. :meth:`compute_jacobian` is Dh, the derivative of the
    unclipped error (and of :meth:`compute_error` where the bound is not reached). The default
    0.02 keeps the Panda within its velocity limits at dt = 0.05 s from 0.45 away, the hand
    held (measured: 1.14 rad/s, 0.53 of the 2.175 rad/s limit; 0.05 asks 2.86 rad/s of mink and
    puts pink at its limit). It is per step: at a smaller dt the same bound allows a faster rate.
    """

    map: AugmentingMap
    h0: np.ndarray | None
    cost: Any
    gain: float

    def __init__(self, ritz_map: AugmentingMap, q0=None, cost=1.0, gain: float = 1.0,
                 lm_damping: float = 0.0, *, joints=None, model=None,
                 max_correction: float | None = MAX_CORRECTION):
        if not isinstance(ritz_map, AugmentingMap):
            raise ValueError(f"ritz_map must be an AugmentingMap, got {shown(ritz_map)}")
        s, n = ritz_map.s, ritz_map.n
        weights = finite_rows(cost, "cost", None, f"one weight or s = {s}")
        if weights.ndim > 1 or weights.size not in (1, s) or np.any(weights < 0):
            raise ValueError(f"cost must be one weight or s = {s}, each >= 0, got {shown(cost)}")
        gain = non_negative(gain, "gain", maximum=1.0)
        lm_damping = non_negative(lm_damping, "lm_damping")
        if max_correction is not None:
            try:
                max_correction = positive(max_correction, "max_correction")
            except ValueError:
                raise ValueError(f"max_correction must be a positive number (the largest "
                                 f"|gain e| a step asks for, in the map's units) or None for "
                                 f"no bound, got {shown(max_correction)}") from None
        super().__init__(cost=np.broadcast_to(weights, (s,)).copy(),  # type: ignore[call-arg]
                         gain=gain, lm_damping=lm_damping)  # the library's Task, next in the MRO
        self.map, self.max_correction, self.h0 = ritz_map, max_correction, None
        self._selection = joint_selection(joints, n)
        self.joints: tuple[ModelJoint, ...] | None = None  #: the selected joints, once resolved
        self._model: Any = None
        if model is not None:
            self._resolve(model)
        if q0 is not None:
            self.h0 = ritz_map.h(finite_rows(
                q0, "q0", n, f"the map's n = {n} joint values (for a whole configuration "
                f"use set_target_from_configuration)", batched=False))

    @staticmethod
    def _model_joints(model) -> tuple[ModelJoint, ...]:
        """The library's model's joints (the library's task class gives them)."""
        raise NotImplementedError

    def _resolve(self, model) -> None:
        if self._model is not model:
            self.joints = select_joints(self._model_joints(model), model.nq, self._selection,
                                        self.map.n)
            self._q_index = np.array([j.idx_q for j in self.joints])
            self._v_index = np.array([j.idx_v for j in self.joints])
            self._model = model

    def map_coordinates(self, configuration) -> np.ndarray:
        """q_a: the map's n coordinates of ``configuration.q``."""
        self._resolve(configuration.model)
        return np.asarray(configuration.q)[self._q_index]

    def set_target(self, h0) -> None:
        """h0, the map's s values to hold."""
        s = self.map.s
        self.h0 = finite_rows(h0, "h0", s, f"the map's s = {s} values", batched=False).copy()

    def set_target_from_configuration(self, configuration) -> None:
        """h0 = h(q_a) at ``configuration``: hold the map where the robot is."""
        self.h0 = self.map.h(self.map_coordinates(configuration))

    def compute_unclipped_error(self, configuration) -> np.ndarray:
        """e(q) = h(q_a) - h0, shape (s,)."""
        if self.h0 is None:
            raise ValueError("the task has no target h0: call set_target_from_configuration"
                             "(configuration) or set_target(h0), or pass q0")
        return self.map.h(self.map_coordinates(configuration)) - self.h0

    def compute_error(self, configuration) -> np.ndarray:
        """e(q) scaled to ``|gain e| <= max_correction``, shape (s,): what the library multiplies
        by -gain (the step's asked change of h)."""
        e = self.compute_unclipped_error(configuration)
        step = self.gain * float(np.linalg.norm(e))
        if self.max_correction is None or step <= self.max_correction:
            return e
        return e * (self.max_correction / step)

    def compute_jacobian(self, configuration) -> np.ndarray:
        """Dh(q_a) in the selected joints' velocity columns, zeros elsewhere: (s, nv)."""
        Dh = self.map.Dh(self.map_coordinates(configuration))
        J = np.zeros((self.map.s, self._model.nv))
        J[:, self._v_index] = Dh
        return J

    def __repr__(self) -> str:
        joints: list | str
        if self.joints is not None:
            joints = [j.name for j in self.joints]
        elif self._selection is None:
            joints = f"the model's {self.map.n}"
        else:
            joints = list(self._selection)
        cost = np.asarray(self.cost).tolist()
        return (f"{type(self).__name__}(s={self.map.s}, joints={joints}, cost={cost}, "
                f"gain={self.gain}, max_correction={self.max_correction})")


#: the former name of :class:`RepeatabilityTerms`
AugmentingMapTerms = RepeatabilityTerms


class NullSpacePostureTerms:
    """The posture task in the null space of the frame task (the formulation of IsaacLab's
    ``NullSpacePostureTask`` for pink): e(q) = q - q_ref and, as its Jacobian, the projector

    .. math:: N(q) = I - J(q)^+ J(q),

    J the robot's task Jacobian (``primary``: q -> J, (m, n)), so the QP's posture cost
    ``|N Delta q + gain e|^2`` asks only for motion the frame task leaves free: with no limit active
    the QP separates into the frame task on the row space of J and the posture on its kernel,
    the frame's tracking untouched, while the redundant motion is still pulled to q_ref (both
    libraries mix this class into their ``Task``)."""

    primary: Any
    target: np.ndarray
    cost: Any  #: the library Task's
    gain: float

    def _posture(self, primary, q_ref) -> None:
        self.primary, self.target = primary, np.array(q_ref, dtype=float)

    def compute_error(self, configuration) -> np.ndarray:
        """e(q) = q - q_ref, shape (n,)."""
        return np.asarray(configuration.q, dtype=float) - self.target

    def compute_jacobian(self, configuration) -> np.ndarray:
        """N(q) = I - J^+ J, shape (n, n)."""
        J = self.primary(np.asarray(configuration.q, dtype=float))
        return np.eye(J.shape[-1]) - np.linalg.pinv(J) @ J

    def __repr__(self) -> str:
        return f"NullSpacePostureTask(cost={np.asarray(self.cost).tolist()}, gain={self.gain})"


#: the posture kinds of :class:`PeerIK` without a map: the library's own PostureTask, or the
#: posture in the frame task's null space (:class:`NullSpacePostureTerms`)
POSTURES = ("plain", "null-space")


class PeerIK(ABC):
    """One library's differential IK on ``robot`` at step ``dt``: :meth:`velocity` q' for a
    target y_d, :meth:`right_inverse` its effective J#. ``q_ref``: the posture task's target
    (default the robot's start ``q0``); ``ritz_map`` (with ``q0``): the augmenting map as an
    equality constraint instead of the posture task (``as_constraint=False``: as a task of
    ``ritz_cost``). ``limits``: (lower, upper) joint limits to enforce instead of the URDF's."""

    library = ""

    def __init__(self, robot, dt: float, *, q0=None, q_ref=None,
                 ritz_map: AugmentingMap | None = None, as_constraint: bool = True,
                 ritz_cost: float = 1.0, limits=None, posture: str = "plain"):
        self.robot = make_robot(robot)
        if posture not in POSTURES:
            raise ValueError(f"posture must be one of {', '.join(POSTURES)}, got {shown(posture)}")
        self.posture_kind = posture
        self.dt = positive(dt, "dt")
        self.twin, self.position_axes = urdf_twin(self.robot)
        n = self.robot.n
        q0 = None if q0 is None else self._check_q(q0, "q0")
        q_ref = q0 if q_ref is None else self._check_q(q_ref, "q_ref")
        if ritz_map is not None:
            if not isinstance(ritz_map, AugmentingMap):
                raise ValueError(f"ritz_map must be an AugmentingMap or None, got "
                                 f"{shown(ritz_map)}")
            if q0 is None:
                raise ValueError("ritz_map needs q0: the task keeps h(q) at h(q0)")
            if ritz_map.n != n:
                raise ValueError(f"ritz_map is for n = {ritz_map.n} joints; {self.robot!r} has "
                                 f"n = {n}")
        elif q_ref is None:
            raise ValueError("give q_ref (the posture task's target) or q0")
        self.ritz_map, self.as_constraint = ritz_map, as_constraint
        twin = self.twin
        limits = self.twin.joint_limits if limits is None else limits
        if limits is None:
            raise ValueError(f"{twin!r} has no joint limits; pass limits=(lower, upper)")
        if not (isinstance(limits, (tuple, list, np.ndarray)) and len(limits) == 2):
            raise ValueError(f"limits must be (lower, upper), got {shown(limits)}")
        lo, hi = (finite_rows(b, f"limits[{i}]", n, f"{n} joint limits", batched=False)
                  for i, b in enumerate(limits))
        if not np.all(lo < hi):
            raise ValueError(f"limits must have lower < upper in every joint, got "
                             f"{shown(lo)} and {shown(hi)}")
        #: the joint limits the solver enforces (the URDF's, or ``limits``)
        self.joint_limits = (lo.copy(), hi.copy())
        self._build(q_ref, q0, ritz_cost)
        self._R_ref = self._frame_rotation(np.asarray(twin.q_ref, dtype=float)) \
            if twin.task == "pose" else np.eye(3)

    def __repr__(self) -> str:
        kind = "ritz" if self.ritz_map is not None else f"{self.posture_kind} posture"
        return f"{type(self).__name__}({self.robot!r}, dt={self.dt}, {kind})"

    def _check_q(self, q, name) -> np.ndarray:
        return finite_rows(q, name, self.robot.n, f"{self.robot.n} joint angles", batched=False)

    def position_cost(self) -> np.ndarray:
        """1 on the frame's task axes, 0 on the others (the planar arm's z)."""
        cost = np.zeros(3)
        cost[self.position_axes] = SETTINGS[self.library]["position_cost"]
        return cost

    def orientation_cost(self) -> np.ndarray:
        cost = SETTINGS[self.library]["orientation_cost"]
        return np.full(3, cost if self.twin.task == "pose" else 0.0)

    def frame_target(self, y_d, q) -> tuple[np.ndarray, np.ndarray]:
        """The frame's target (position, rotation) for the task coordinates ``y_d``: position
        entries on the task axes (the rest as at q), rotation R_ref exp(phi_d) for a pose."""
        m = self.robot.m
        y_d = finite_rows(y_d, "y_d", m, f"the m = {m} task coordinates", batched=False)
        p, R = self._frame_pose(q)
        p = p.copy()
        p[self.position_axes] = y_d[: self.position_axes.size]
        if self.twin.task == "pose":
            R = self._R_ref @ Rotation.from_rotvec(y_d[3:6]).as_matrix()
        return p, R

    def velocity(self, q, y_d) -> np.ndarray:
        """q' = Delta q / dt of one QP: the frame toward ``y_d`` (the robot's task
        coordinates) from ``q``; :class:`PeerFailure` when the solver gives none."""
        q = self._check_q(q, "q")
        p, R = self.frame_target(y_d, q)
        try:
            v = np.asarray(self._solve(q, p, R), dtype=float)
        except PeerFailure:
            raise
        except Exception as err:  # the library's own error types (NoSolutionFound, limits)
            raise PeerFailure(f"{self.library} at q = {np.round(q, 6).tolist()}: "
                              f"{type(err).__name__}: {err}") from None
        if v.shape != (self.robot.n,) or not np.all(np.isfinite(v)):
            raise PeerFailure(f"{self.library} gave a non-finite velocity at q = "
                              f"{np.round(q, 6).tolist()}")
        return v

    def right_inverse(self, q, step: float = PROBE_STEP) -> np.ndarray:
        """J#_eff(q), shape (n, m): column j is (q'(y(q) + step e_j) - q'(y(q))) dt / step, the
        response to the task velocity e_j (the frame task's gain is 1: the target offset is
        reached in one step) minus the response to zero."""
        q = self._check_q(q, "q")
        y = self.robot.forward(q)
        base = self.velocity(q, y)
        cols = [(self.velocity(q, y + step * e) - base) * self.dt / step
                for e in np.eye(self.robot.m)]
        return np.stack(cols, axis=-1)

    @abstractmethod
    def _build(self, q_ref, q0, ritz_cost) -> None:
        """Create the library's configuration, tasks, limits and constraints."""

    @abstractmethod
    def _frame_pose(self, q) -> tuple[np.ndarray, np.ndarray]:
        """The frame's world position and rotation at q (the library's forward kinematics)."""

    def _frame_rotation(self, q) -> np.ndarray:
        return self._frame_pose(q)[1]

    @abstractmethod
    def _solve(self, q, p, R) -> np.ndarray:
        """One QP from q with the frame target (p, R)."""
