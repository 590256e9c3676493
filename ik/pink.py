"""The Ritz map as a task for pink (Pinocchio differential IK; the ``peers`` extra), and pink's
arm-example IK as a :class:`~ikgym.ik.peers.PeerIK`.

>>> from ikgym.fitting import AugmentingMap, Linear
>>> h = AugmentingMap(Linear(3), [0.485, -0.064, 0.107])
>>> RepeatabilityTask(h, q0=[0.3, 0.4, 0.5], cost=1.0)
RepeatabilityTask(s=1, joints=the model's 3, cost=[1.0], gain=1.0, max_correction=0.02)
"""

from __future__ import annotations

import re

import numpy as np

from ..robots import require_extra
from ..robots.validation import shown
from .peers import (
    SETTINGS,
    ModelJoint,
    NullSpacePostureTerms,
    PeerFailure,
    PeerIK,
    RepeatabilityTerms,
)

require_extra("peers", "pink", "pinocchio", "qpsolvers", "daqp")
import pink  # noqa: E402  (after the one-line message for a missing extra)
import pinocchio as pin  # noqa: E402
from pink.tasks import DampingTask, FrameTask, PostureTask, Task  # noqa: E402

#: Pinocchio's joint model short names (without "JointModel") by kind; a joint of none of
#: these kinds is named by its short name ("spherical", "planar", "mimic", ...)
_KINDS = {"revolute": r"R[XYZ]|RevoluteUnaligned", "prismatic": r"P[XYZ]|PrismaticUnaligned",
          "continuous (unbounded revolute)": r"RUB[XYZ]|RevoluteUnboundedUnaligned",
          "free": r"FreeFlyer", "helical": r"H[XYZ]|HelicalUnaligned"}


def _kind(joint) -> str:
    name = joint.shortname().removeprefix("JointModel")
    return next((kind for kind, pattern in _KINDS.items() if re.fullmatch(pattern, name)),
                name.lower())


def pinocchio_joints(model) -> tuple[ModelJoint, ...]:
    """The joints of a Pinocchio model (the universe aside): name, kind, idx_q, nq, idx_v, nv."""
    if not isinstance(model, pin.Model):
        raise ValueError(f"model must be a pinocchio.Model (pink.Configuration's model), got "
                         f"{shown(model)}")
    return tuple(ModelJoint(model.names[i], _kind(joint), joint.idx_q, joint.nq, joint.idx_v,
                            joint.nv) for i, joint in enumerate(model.joints) if i > 0)


class RepeatabilityTask(RepeatabilityTerms, Task):
    """h(q_a) = h0, the fitted augmenting map held at its target on the joints that carry it:

    .. math:: e(q) = h(q_a) - h_0, \\qquad J(q) = Dh(q_a)\\, S_a,

    in pink's task interface (QP cost 1/2 |J Delta q + gain e|^2 weighted by ``cost``, one entry
    or s). Give it to ``pink.solve_ik(..., constraints=[task])`` to hold h exactly, the extended
    Jacobian's condition, with pink's limits still on.

    ``RepeatabilityTask(ritz_map, q0=None, cost=1.0, gain=1.0, lm_damping=0.0, *, joints=None,
    model=None, max_correction=0.02)``: ``joints`` names the map's n joints in the Pinocchio
    model (or gives their q indices; the columns are the joints' ``idx_v``), so the map fits
    any model (fingers, two arms, a floating base); ``gain`` is pink's task gain, a fraction in
    [0, 1] per step, NOT ``RepeatableIK.gain`` (a rate gamma in 1/s; gain ~= gamma dt for small
    gamma dt). All of it is :class:`~ikgym.ik.peers.RepeatabilityTerms`'s.
    """

    _model_joints = staticmethod(pinocchio_joints)


#: the former name of :class:`RepeatabilityTask` (the same class)
AugmentingMapTask = RepeatabilityTask


def pinocchio_model(arm):
    """The arm's Pinocchio model as read from its URDF, locked joints removed at their values."""
    model = pin.buildModelFromUrdf(arm.urdf)
    if arm.locked_joints:
        q = pin.neutral(model)
        ids = [model.getJointId(name) for name in arm.locked_joints]
        for j, value in zip(ids, arm.locked_values, strict=True):
            q[model.joints[j].idx_q] = value
        model = pin.buildReducedModel(model, ids, q)
    return model


class NullSpacePostureTask(NullSpacePostureTerms, Task):
    """q -> q_ref in the null space of the task Jacobian ``primary`` (q -> J) in pink's task
    interface (:class:`~ikgym.ik.peers.NullSpacePostureTerms`)."""

    def __init__(self, primary, q_ref, cost: float, gain: float = 1.0, lm_damping: float = 0.0):
        super().__init__(cost=float(cost), gain=gain, lm_damping=lm_damping)
        self._posture(primary, q_ref)


class PinkIK(PeerIK):
    """pink's differential IK (``pink.solve_ik``) with the settings of its ``arm_panda.py``
    example (:data:`ikgym.ik.peers.SETTINGS`)."""

    library = "pink"

    def _build(self, q_ref, q0, ritz_cost) -> None:
        twin, cfg = self.twin, SETTINGS["pink"]
        model = pinocchio_model(twin)
        if tuple(model.names[1:]) != twin.joint_names:
            raise ValueError(f"Pinocchio's joints {tuple(model.names[1:])} differ from "
                             f"{twin.joint_names}")
        model.lowerPositionLimit, model.upperPositionLimit = self.joint_limits
        self.model = model
        start = q_ref if q_ref is not None else q0
        self.configuration = pink.Configuration(model, model.createData(), start)
        self.frame = FrameTask(twin.ee_frame, position_cost=self.position_cost(),
                               orientation_cost=self.orientation_cost(),
                               lm_damping=cfg["lm_damping"])
        self.tasks: list = [self.frame]
        self.constraints: list = []
        if self.ritz_map is None:
            if self.posture_kind == "null-space":
                self.posture = NullSpacePostureTask(self.robot.jacobian, q_ref,
                                                    cfg["posture_cost"])
            else:
                self.posture = PostureTask(cost=cfg["posture_cost"])
                self.posture.set_target(q_ref)
            self.tasks += [self.posture, DampingTask(cost=cfg["damping_task_cost"])]
        else:
            task = RepeatabilityTask(self.ritz_map, q0, cost=ritz_cost, model=model)
            (self.constraints if self.as_constraint else self.tasks).append(task)

    def _frame_pose(self, q):
        self.configuration.update(q)
        T = self.configuration.get_transform_frame_to_world(self.twin.ee_frame)
        return T.translation.copy(), T.rotation.copy()

    def _solve(self, q, p, R):
        self.configuration.update(q)
        self.frame.set_target(pin.SE3(R, p))
        cfg = SETTINGS["pink"]
        try:
            return pink.solve_ik(self.configuration, self.tasks, self.dt, solver=cfg["solver"],
                                 damping=cfg["damping"], constraints=self.constraints or None)
        except pink.exceptions.NoSolutionFound as err:
            raise PeerFailure(f"pink: the QP has no solution at q = "
                              f"{np.round(q, 6).tolist()} ({err})") from None
