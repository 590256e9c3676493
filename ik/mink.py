"""The Ritz map as a task for mink (MuJoCo differential IK; the ``peers`` extra), and mink's
arm-example IK as a :class:`~ikgym.ik.peers.PeerIK`.

>>> from ikgym.fitting import AugmentingMap, Linear
>>> h = AugmentingMap(Linear(3), [0.485, -0.064, 0.107])
>>> task = RepeatabilityTask(h, q0=[0.3, 0.4, 0.5], cost=1.0)
>>> task.cost
array([1.])
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..robots import require_extra
from ..robots.urdf import without_geometry
from ..robots.validation import shown
from .peers import (
    SETTINGS,
    ModelJoint,
    NullSpacePostureTerms,
    PeerFailure,
    PeerIK,
    RepeatabilityTerms,
)

require_extra("peers", "mink", "mujoco", "daqp")
import mink  # noqa: E402  (after the one-line message for a missing extra)
import mujoco  # noqa: E402

#: MuJoCo's joint types: kind, coordinates, velocities
_KINDS = {mujoco.mjtJoint.mjJNT_HINGE: ("revolute", 1, 1),
          mujoco.mjtJoint.mjJNT_SLIDE: ("prismatic", 1, 1),
          mujoco.mjtJoint.mjJNT_BALL: ("ball", 4, 3),
          mujoco.mjtJoint.mjJNT_FREE: ("free", 7, 6)}


def mujoco_joints(model) -> tuple[ModelJoint, ...]:
    """The joints of a MuJoCo model: name, kind, qpos address (jnt_qposadr), dof address
    (jnt_dofadr)."""
    if not isinstance(model, mujoco.MjModel):
        raise ValueError(f"model must be a mujoco.MjModel (mink.Configuration's model), got "
                         f"{shown(model)}")
    joints = []
    for j in range(model.njnt):
        kind, nq, nv = _KINDS[mujoco.mjtJoint(model.jnt_type[j])]
        joints.append(ModelJoint(model.joint(j).name, kind, int(model.jnt_qposadr[j]), nq,
                                 int(model.jnt_dofadr[j]), nv))
    return tuple(joints)


class RepeatabilityTask(RepeatabilityTerms, mink.Task):
    """h(q_a) = h0, the fitted augmenting map held at its target on the joints that carry it:

    .. math:: e(q) = h(q_a) - h_0, \\qquad J(q) = Dh(q_a)\\, S_a,

    in mink's task interface (QP cost 1/2 |J Delta q + gain e|^2 weighted by ``cost``, one entry
    or s). Give it to ``mink.solve_ik(..., constraints=[task])`` to hold h exactly, the extended
    Jacobian's condition, with mink's limits still on.

    ``RepeatabilityTask(ritz_map, q0=None, cost=1.0, gain=1.0, lm_damping=0.0, *, joints=None,
    model=None, max_correction=0.02)``: ``joints`` names the map's n joints in the MjModel (or
    gives their qpos indices), so the map fits any model (fingers, two arms, a floating base);
    ``gain`` is mink's task gain, a fraction in [0, 1] per step, NOT ``RepeatableIK.gain`` (a
    rate gamma in 1/s; gain ~= gamma dt for small gamma dt). All of it is
    :class:`~ikgym.ik.peers.RepeatabilityTerms`'s.
    """

    _model_joints = staticmethod(mujoco_joints)


#: the former name of :class:`RepeatabilityTask` (the same class)
AugmentingMapTask = RepeatabilityTask


class NullSpacePostureTask(NullSpacePostureTerms, mink.Task):
    """q -> q_ref in the null space of the task Jacobian ``primary`` (q -> J) in mink's task
    interface (:class:`~ikgym.ik.peers.NullSpacePostureTerms`); ``cost``: one weight for every
    joint of q_ref."""

    def __init__(self, primary, q_ref, cost: float, gain: float = 1.0, lm_damping: float = 0.0):
        super().__init__(cost=np.full(len(q_ref), float(cost)), gain=gain, lm_damping=lm_damping)
        self._posture(primary, q_ref)


class MinkIK(PeerIK):
    """mink's differential IK (``mink.solve_ik``) with the settings of its ``arm_iiwa.py``
    example (:data:`ikgym.ik.peers.SETTINGS`)."""

    library = "mink"

    def _build(self, q_ref, q0, ritz_cost) -> None:
        twin, cfg = self.twin, SETTINGS["mink"]
        model = mujoco.MjModel.from_xml_string(without_geometry(twin.urdf, twin.locked_joints))
        names = tuple(model.joint(i).name for i in range(model.njnt))
        if names != twin.joint_names:
            raise ValueError(f"MuJoCo's joints {names} differ from {twin.joint_names}")
        self.model, self.configuration = model, mink.Configuration(model)
        self.frame = mink.FrameTask(frame_name=twin.ee_frame, frame_type="body",
                                    position_cost=self.position_cost(),
                                    orientation_cost=self.orientation_cost(),
                                    lm_damping=cfg["lm_damping"])
        self.tasks: list = [self.frame]
        self.constraints: list = []
        self.posture: Any = None
        if self.ritz_map is None and self.posture_kind == "null-space":
            self.posture = NullSpacePostureTask(self.robot.jacobian, q_ref, cfg["posture_cost"])
            self.tasks.append(self.posture)
        elif self.ritz_map is None:
            self.posture = mink.PostureTask(model, cost=cfg["posture_cost"])
            self.posture.set_target(q_ref)
            self.tasks.append(self.posture)
        else:
            task = RepeatabilityTask(self.ritz_map, q0, cost=ritz_cost, model=model)
            (self.constraints if self.as_constraint else self.tasks).append(task)
        model.jnt_range[:] = np.column_stack(self.joint_limits)
        model.jnt_limited[:] = 1
        self.limits = [mink.ConfigurationLimit(model)]

    def _frame_pose(self, q):
        self.configuration.update(q)
        T = self.configuration.get_transform_frame_to_world(self.twin.ee_frame, "body")
        return T.translation(), T.rotation().as_matrix()

    def _solve(self, q, p, R):
        self.configuration.update(q)
        self.frame.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(R), p))
        cfg = SETTINGS["mink"]
        try:
            return mink.solve_ik(self.configuration, self.tasks, self.dt, cfg["solver"],
                                 damping=cfg["damping"], limits=self.limits,
                                 constraints=self.constraints or None)
        except mink.NoSolutionFound as err:
            raise PeerFailure(f"mink: the QP has no solution at q = "
                              f"{np.round(q, 6).tolist()} ({err})") from None
