"""MuJoCo as the physics of the dynamic envs of 3-D arms (``backend="mujoco"``, robots extra).

MuJoCo reads the arm's own URDF with the meshes dropped (:func:`ikgym.robots.urdf.without_geometry`;
the inertias are what matter), locked joints made fixed, joint damping and joint-limit constraints
switched off, the model's armature and gravity: the mechanism of :class:`ikgym.robots.UrdfArm`,
which the tests check to 1e-8 in M, C q' + D and J. For the PUMA 560 it reads the URDF built from
the AKB link table (:func:`ikgym.robots.urdf.akb_puma_urdf`, motor inertias as armature), a model
independent of the printed one the controller uses (they differ by up to 0.33 kg m^2 in M11).
MuJoCo integrates the motion (its RK4) with the joint torque applied as ``qfrc_applied`` and held
over each substep; the controller keeps using ikgym's model, as the pymunk backend does for the 3R.
"""

from __future__ import annotations

import tempfile
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..robots import Puma560, UrdfArm, require_extra
from ..robots.akb import AKB_MOTOR
from ..robots.urdf import akb_puma_urdf, without_geometry


@lru_cache(maxsize=1)
def akb_puma() -> UrdfArm:
    """The AKB PUMA (joints 1-4, motor inertias) as a URDF arm, written once per process."""
    path = Path(tempfile.mkdtemp(prefix="ikgym-")) / "puma560_akb.urdf"
    path.write_text(akb_puma_urdf())
    return UrdfArm(path, "link4", axes=(0, 1), armature=AKB_MOTOR)


def physics_arm(robot) -> UrdfArm:
    """The URDF arm MuJoCo simulates for ``robot``: itself, or the AKB PUMA for ``Puma560``."""
    if isinstance(robot, UrdfArm):
        return robot
    if isinstance(robot, Puma560):
        if not robot.printed:  # the AKB arm is the printed model's twin, not a perturbed one's
            raise ValueError(f"backend='mujoco' simulates the AKB link table of the printed "
                             f"PUMA 560, not {robot!r} (other dynamics coefficients); use "
                             f"backend='analytic'")
        return akb_puma()
    raise ValueError(f"backend='mujoco' needs a URDF arm (ikgym.robots.UrdfArm) or the PUMA 560, "
                     f"not {robot!r}; use backend='analytic'")


class MujocoArm:
    """A URDF arm in MuJoCo, stepped with joint torques: ``step(dt, tau)``, then ``q``, ``qd``."""

    def __init__(self, robot: UrdfArm, q0, qd0):
        mujoco = require_extra("robots", "mujoco")
        self._mj = mujoco
        if any(v != 0.0 for v in robot.locked_values):
            raise ValueError(f"backend='mujoco' fixes locked joints at 0, but {robot!r} locks "
                             f"them at {robot.locked_values}; lock them at 0 (locked_values)")
        model = mujoco.MjModel.from_xml_string(without_geometry(robot.urdf, robot.locked_joints))
        names = tuple(model.joint(i).name for i in range(model.njnt))
        if names != robot.joint_names or model.nv != robot.n:
            raise ValueError(f"MuJoCo's joints {names} differ from the model's "
                             f"{robot.joint_names}; backend='mujoco' needs a serial URDF arm")
        model.dof_damping[:] = 0.0  # ikgym's model has neither viscous nor dry friction
        model.dof_frictionloss[:] = 0.0
        model.dof_armature[:] = robot.armature
        model.jnt_limited[:] = 0
        model.opt.gravity[:] = robot.gravity_vector
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        self.model, self.data = model, mujoco.MjData(model)
        self.data.qpos[:], self.data.qvel[:] = q0, qd0
        mujoco.mj_forward(model, self.data)

    def step(self, dt: float, tau) -> None:
        self.model.opt.timestep = dt
        self.data.qfrc_applied[:] = tau
        self._mj.mj_step(self.model, self.data)

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos.copy()

    @property
    def qd(self) -> np.ndarray:
        return self.data.qvel.copy()
