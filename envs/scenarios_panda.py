"""The Panda's scenarios (data) and the ``ikgym/Panda-v0``, ``ikgym/Panda-Dynamics-v0`` makers.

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

from functools import lru_cache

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


@lru_cache(maxsize=16)
def ritz_map(robot_task: str = "pose", basis: str = "linear", degree: int = 1,
             weight: str = "inertia"):
    """The Ritz map of the Panda envs (fitted once per process and kept: maps are immutable)."""
    from ..fitting import fit
    from ..robots import panda

    robot = panda(robot_task)
    return fit(robot, basis, fit_region(robot), degree=degree, points=FIT_POINTS,
               weight=weight).map


def _panda_env(cls, robot_task, inverse, task, ritz_map_, basis, degree, kwargs):
    from ..robots import panda

    if inverse == "ej" and ritz_map_ is None:
        ritz_map_ = ritz_map(robot_task, basis, degree)
    return cls(panda(robot_task), inverse, task, ritz_map=ritz_map_, basis=basis,
               degree=degree, **kwargs)


def make_kinematic(inverse: str = "ej", task: str = "reach", *, robot_task: str = "pose",
                   ritz_map=None, basis: str = "linear", degree: int = 1, **kwargs):
    """``ikgym/Panda-v0``: :class:`~ikgym.envs.kinematic.KinematicEnv` on the Panda."""
    from .kinematic import KinematicEnv

    return _panda_env(KinematicEnv, robot_task, inverse, task, ritz_map, basis, degree, kwargs)


def make_dynamic(inverse: str = "ej", task: str = "hold", *, robot_task: str = "pose",
                 ritz_map=None, basis: str = "linear", degree: int = 1,
                 gamma0_gain: float = HOLD_GAIN, backend: str = "analytic", **kwargs):
    """``ikgym/Panda-Dynamics-v0``: :class:`~ikgym.envs.dynamic.DynamicEnv` (torque control
    through Pinocchio's dynamics) on the Panda, Gamma_0 toward :data:`HOLD_Q_REF`;
    ``backend="mujoco"``: MuJoCo integrates the motion
    (:class:`~ikgym.envs.mujoco_arm.MujocoDynamicEnv`)."""
    from .dynamic import DynamicEnv

    kwargs["gamma0_gain"] = gamma0_gain
    if backend == "mujoco":
        from .mujoco_arm import MujocoDynamicEnv

        return _panda_env(MujocoDynamicEnv, robot_task, inverse, task, ritz_map, basis, degree,
                          kwargs)
    kwargs["backend"] = backend
    return _panda_env(DynamicEnv, robot_task, inverse, task, ritz_map, basis, degree, kwargs)


#: env id -> entry point (registered by ``ikgym.envs``, apart from the 3R/PUMA ENV_IDS)
PANDA_ENV_IDS = {
    "ikgym/Panda-v0": "ikgym.envs.scenarios_panda:make_kinematic",
    "ikgym/Panda-Dynamics-v0": "ikgym.envs.scenarios_panda:make_dynamic",
}
