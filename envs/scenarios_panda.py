"""The Panda's scenarios, as data (the ``ikgym/Panda-v0`` makers are in :mod:`ikgym.envs.panda`).

The paper's three experiments, transferred to the 7-DOF Franka Panda (``robots.panda``, pose task
m = 6, s = 1; ``robot_task="position"`` gives m = 3, s = 4) around its ready pose:

* reach: from the ready pose to the hand pose y_d = k(q_target), reachable by construction;
* cycle: the closed path through the hand poses of three configurations, A -> B -> C -> A;
* hold: the hand held at its start pose under a null-space torque toward a reference,
  Gamma_0 = -1 (q - q_ref) (the 3R's printed Gamma_0 = 2 (q - q_ref) pushes away from q_ref and
  makes every Panda run diverge within 1.5 s, the DC inverse's included).

The Ritz map of the envs is fitted over :data:`FIT_REGION`, the box of +-0.5 rad around the ready
pose that holds these paths (the joint-limit box is the fit's default, but a linear h over it is
hardly better than none: E/D = 0.97). Constructing the envs needs the ``robots`` extra.
"""

from __future__ import annotations

import numpy as np

#: Franka's ready pose [rad] (``robots.presets.PANDA_READY``)
READY = (0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4)
_R = np.array(READY)
#: reach: y_d = k(Q_TARGET) for the pose task (or its position for the position task)
Q_TARGET = tuple(_R + (0.3, 0.2, -0.2, 0.3, 0.1, -0.2, 0.2))
#: cycle: the corners A, B, C of the closed path are the hand poses of these configurations
CYCLE_Q = (READY, Q_TARGET, tuple(_R + (-0.2, 0.3, 0.2, 0.2, -0.2, 0.2, -0.1)))
#: hold: reference of the null-space torque, and its gain (negative: toward q_ref)
HOLD_Q_REF = tuple(_R + (0.5, -0.3, 0.5, 0.3, 0.0, 0.0, 0.0))
HOLD_GAIN = -1.0
#: what the bench's hold scenario passes to DynamicEnv for these robots
HOLD_KWARGS = {"panda": {"gamma0_gain": HOLD_GAIN}}
#: the box over which the envs' and the bench's Ritz maps are fitted
FIT_REGION = (tuple(_R - 0.5), tuple(_R + 0.5))
#: quadrature points of the envs' fit (Sobol; coefficients to about 1e-3 relative)
FIT_POINTS = 4096

#: y_d = k(Q_TARGET), the hand pose (position [m], rotation vector relative to the ready pose
#: [rad]) of the pose task; the position task's is its first three entries (tests recompute it)
Y_TARGET = (0.3335479111789981, 0.04371540827496115, 0.543457681220725, 0.18807272207808334,
            -0.14143000482566653, 0.04656454457612811)

#: the scenario keys (``UrdfArm.scenario`` of the presets) and the tables of ``envs.tasks``
SCENARIOS = ("panda", "panda-position")
REACH = {"panda": (READY, Y_TARGET), "panda-position": (READY, Y_TARGET[:3])}
CYCLE = dict.fromkeys(SCENARIOS, CYCLE_Q)
HOLD = dict.fromkeys(SCENARIOS, HOLD_Q_REF)


def fit_region(robot):
    """The Panda's fitting box for a Panda preset, else None (the fit's default)."""
    from ..fitting import Box

    if getattr(robot, "scenario", None) in SCENARIOS:
        return Box(*FIT_REGION)
    return None
