"""The Ritz map as a task for pink (Pinocchio differential IK; the ``peers`` extra), and pink's
arm-example IK as a :class:`~ikgym.ik.peers.PeerIK`.

>>> from ikgym.fitting import AugmentingMap, Linear
>>> h = AugmentingMap(Linear(3), [0.485, -0.064, 0.107])
>>> AugmentingMapTask(h, q0=[0.3, 0.4, 0.5], cost=1.0)
AugmentingMapTask(s=1, cost=[1.0], gain=1.0)
"""

from __future__ import annotations

import numpy as np

from ..fitting import AugmentingMap
from ..robots import require_extra
from .peers import SETTINGS, AugmentingMapTerms, PeerFailure, PeerIK

require_extra("peers", "pink", "pinocchio", "qpsolvers", "daqp")
import pink  # noqa: E402  (after the one-line message for a missing extra)
import pinocchio as pin  # noqa: E402
from pink.tasks import DampingTask, FrameTask, PostureTask, Task  # noqa: E402


class AugmentingMapTask(AugmentingMapTerms, Task):
    """h(q) - h(q0) = 0, the fitted augmenting kinematics held at its start value:

    .. math:: e(q) = h(q) - h(q_0), \\qquad J(q) = Dh(q) = c^T D\\phi(q),

    in pink's task interface (QP cost 1/2 |Dh Delta q + gain e|^2 weighted by ``cost``, one
    entry or s); give it to ``pink.solve_ik(..., constraints=[task])`` to hold it exactly,
    the extended Jacobian's condition with pink's limits still on. The Pinocchio model's q must
    be the map's q (one coordinate per joint, in the map's order).
    """

    def __init__(self, ritz_map: AugmentingMap, q0, cost=1.0, gain: float = 1.0,
                 lm_damping: float = 0.0):
        super().__init__(**self._task_args(ritz_map, q0, cost, gain, lm_damping))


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
            self.posture = PostureTask(cost=cfg["posture_cost"])
            self.posture.set_target(q_ref)
            self.tasks += [self.posture, DampingTask(cost=cfg["damping_task_cost"])]
        else:
            task = AugmentingMapTask(self.ritz_map, q0, cost=ritz_cost)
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
