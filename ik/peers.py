"""The field's differential-IK solvers as controllers: one QP per step, the library's own.

mink (on MuJoCo) and pink (on Pinocchio) solve, at each control step of ``dt`` seconds,

.. math:: \\min_{\\Delta q}\\; \\tfrac12 \\|J_f \\Delta q + \\alpha e_f\\|^2_{W_f}
          + \\tfrac12 \\|\\Delta q - (q_{ref} - q)\\|^2_{W_p} + \\tfrac{\\mu}{2} \\|\\Delta q\\|^2
          \\quad \\text{s.t. joint limits},\\qquad \\dot q = \\Delta q / dt,

a frame task on the end effector (toward the reference y_d(t + dt)) plus a posture task toward
q_ref; ``ritz_map`` replaces the posture task by the equality constraint
Dh(q) Delta q = -(h(q) - h(q0)) (:class:`ikgym.ik.mink.AugmentingMapTask`), which keeps h at h(q0)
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


class AugmentingMapTerms:
    """e(q) = h(q) - h(q0) and its Jacobian Dh(q), the terms of both libraries'
    ``AugmentingMapTask`` (:mod:`ikgym.ik.mink`, :mod:`ikgym.ik.pink`), which mix this class
    into their ``Task``."""

    map: AugmentingMap
    h0: np.ndarray
    cost: Any
    gain: float

    def _task_args(self, ritz_map: AugmentingMap, q0, cost, gain, lm_damping) -> dict:
        """Keep the map and h(q0); the library Task's checked arguments: ``cost`` as s weights
        (finite, >= 0), ``gain`` in [0, 1] (both libraries' low-pass gain), ``lm_damping``
        finite and >= 0. A ValueError says what is wrong."""
        if not isinstance(ritz_map, AugmentingMap):
            raise ValueError(f"ritz_map must be an AugmentingMap, got {shown(ritz_map)}")
        s = ritz_map.s
        q0 = finite_rows(q0, "q0", ritz_map.n, f"{ritz_map.n} joint angles", batched=False)
        weights = finite_rows(cost, "cost", None, f"one weight or s = {s}")
        if weights.ndim > 1 or weights.size not in (1, s) or np.any(weights < 0):
            raise ValueError(f"cost must be one weight or s = {s}, each >= 0, got {shown(cost)}")
        self.map, self.h0 = ritz_map, ritz_map.h(q0)
        return {"cost": np.broadcast_to(weights, (s,)).copy(),
                "gain": non_negative(gain, "gain", maximum=1.0),
                "lm_damping": non_negative(lm_damping, "lm_damping")}

    def _q(self, configuration) -> np.ndarray:
        q = configuration.q
        if q.shape != (self.map.n,):
            raise ValueError(f"the configuration has {q.size} coordinates; the map is for "
                             f"n = {self.map.n}")
        return q

    def compute_error(self, configuration) -> np.ndarray:
        """e(q) = h(q) - h(q0), shape (s,)."""
        return self.map.h(self._q(configuration)) - self.h0

    def compute_jacobian(self, configuration) -> np.ndarray:
        """Dh(q), shape (s, n)."""
        return self.map.Dh(self._q(configuration))

    def __repr__(self) -> str:
        cost = np.asarray(self.cost).tolist()
        return f"AugmentingMapTask(s={self.map.s}, cost={cost}, gain={self.gain})"


class PeerIK(ABC):
    """One library's differential IK on ``robot`` at step ``dt``: :meth:`velocity` q' for a
    target y_d, :meth:`right_inverse` its effective J#. ``q_ref``: the posture task's target
    (default the robot's start ``q0``); ``ritz_map`` (with ``q0``): the augmenting map as an
    equality constraint instead of the posture task (``as_constraint=False``: as a task of
    ``ritz_cost``). ``limits``: (lower, upper) joint limits to enforce instead of the URDF's."""

    library = ""

    def __init__(self, robot, dt: float, *, q0=None, q_ref=None,
                 ritz_map: AugmentingMap | None = None, as_constraint: bool = True,
                 ritz_cost: float = 1.0, limits=None):
        self.robot = make_robot(robot)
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
        kind = "ritz" if self.ritz_map is not None else "posture"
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
