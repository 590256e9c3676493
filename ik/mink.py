"""The Ritz map as a task for mink (MuJoCo differential IK; the ``peers`` extra), and mink's
arm-example IK as a :class:`~ikgym.ik.peers.PeerIK`.

>>> from ikgym.fitting import AugmentingMap, Linear
>>> h = AugmentingMap(Linear(3), [0.485, -0.064, 0.107])
>>> task = AugmentingMapTask(h, q0=[0.3, 0.4, 0.5], cost=1.0)
>>> task.cost
array([1.])
"""

from __future__ import annotations

import numpy as np

from ..fitting import AugmentingMap
from ..robots import require_extra
from ..robots.urdf import without_geometry
from .peers import SETTINGS, AugmentingMapTerms, PeerFailure, PeerIK

require_extra("peers", "mink", "mujoco", "daqp")
import mink  # noqa: E402  (after the one-line message for a missing extra)
import mujoco  # noqa: E402


class AugmentingMapTask(AugmentingMapTerms, mink.Task):
    """h(q) - h(q0) = 0, the fitted augmenting kinematics held at its start value:

    .. math:: e(q) = h(q) - h(q_0), \\qquad J(q) = Dh(q) = c^T D\\phi(q),

    in mink's task interface (QP cost 1/2 |Dh Delta q + gain e|^2 weighted by ``cost``, one
    entry or s); give it to ``mink.solve_ik(..., constraints=[task])`` to hold it exactly,
    the extended Jacobian's condition with mink's limits still on. The MuJoCo model's qpos must
    be the map's q (hinge and slide joints only, in the map's order).
    """

    def __init__(self, ritz_map: AugmentingMap, q0, cost=1.0, gain: float = 1.0,
                 lm_damping: float = 0.0):
        super().__init__(**self._task_args(ritz_map, q0, cost, gain, lm_damping))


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
        if self.ritz_map is None:
            self.posture = mink.PostureTask(model, cost=cfg["posture_cost"])
            self.posture.set_target(q_ref)
            self.tasks.append(self.posture)
        else:
            task = AugmentingMapTask(self.ritz_map, q0, cost=ritz_cost)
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
