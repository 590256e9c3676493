"""Arms from the URDFs that the ``example-robot-data`` wheel ships (the ``robots`` extra).

The wheel installs its files under a data prefix and has no Python loader; they are found through
``importlib.metadata``'s list of the distribution's files.
"""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

import numpy as np

from .extras import EXTRAS, MissingExtra, install_hint
from .urdf import UrdfArm

DISTRIBUTION = "example-robot-data"


def shipped_urdf(relative: str) -> Path:
    """The path of ``robots/<relative>`` in the example-robot-data wheel, e.g.
    ``"panda_description/urdf/panda.urdf"``."""
    try:
        dist = metadata.distribution(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        raise MissingExtra(f"this needs the robots extra ({EXTRAS['robots']}), which is not "
                           f"installed ({DISTRIBUTION}); {install_hint('robots')}") from None
    suffix = f"example-robot-data/robots/{relative}"
    for f in dist.files or ():
        if str(f).endswith(suffix):
            return Path(str(dist.locate_file(f)))
    raise ValueError(f"{DISTRIBUTION} ships no {relative!r}; give the path of a URDF file")


#: the Panda's "ready" configuration (Franka's default home pose) [rad]
PANDA_READY = (0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4)


def panda(task: str = "pose", **kwargs) -> UrdfArm:
    """Franka Emika Panda, 7 joints, fingers locked; task of the frame ``panda_hand_tcp``:
    ``"pose"`` (m = 6, s = 1) or ``"position"`` (m = 3, s = 4). The orientation error is
    relative to the hand's rotation at the ready pose :data:`PANDA_READY` (``q_ref``).

    >>> arm = panda()
    >>> arm.n, arm.m, arm.s, panda("position").s
    (7, 6, 1, 4)
    """
    kwargs.setdefault("q_ref", PANDA_READY)
    arm = UrdfArm(shipped_urdf("panda_description/urdf/panda.urdf"), "panda_hand_tcp", task,
                  locked_joints=("panda_finger_joint1", "panda_finger_joint2"), **kwargs)
    arm.scenario = "panda" if task == "pose" else "panda-position"
    return arm


def xarm7(task: str = "pose", **kwargs) -> UrdfArm:
    """UFactory xArm7, 7 joints; task of the frame ``link_eef`` (pose: s = 1, position: s = 4).

    >>> arm = xarm7()
    >>> arm.n, arm.m, arm.s
    (7, 6, 1)
    """
    return UrdfArm(shipped_urdf("xarm_description/urdf/xarm7.urdf"), "link_eef", task, **kwargs)


def ur5(task: str = "position", **kwargs) -> UrdfArm:
    """Universal Robots UR5, 6 joints, joint-limited URDF; position of ``tool0`` (s = 3).

    >>> arm = ur5()
    >>> arm.n, arm.m, arm.s
    (6, 3, 3)
    """
    return UrdfArm(shipped_urdf("ur_description/urdf/ur5_joint_limited_robot.urdf"), "tool0",
                   task, **kwargs)


def panda_mjcf(task: str = "pose", **kwargs):
    """The Panda of :func:`panda` as a MuJoCo model (:class:`~.mjcf.MjcfArm`): MuJoCo compiles
    the same URDF into its own model, fingers free in it and held at 0, and MuJoCo's algorithms
    give every term (tests/test_mjcf.py holds it to the Pinocchio Panda to 1e-12).

    >>> arm = panda_mjcf()
    >>> arm.n, arm.m, arm.s
    (7, 6, 1)
    """
    from .extras import require_extra
    from .mjcf import MjcfArm
    from .urdf import without_geometry

    mujoco = require_extra("robots", "mujoco")
    kwargs.setdefault("q_ref", PANDA_READY)
    model = mujoco.MjModel.from_xml_string(without_geometry(
        shipped_urdf("panda_description/urdf/panda.urdf")))
    arm = MjcfArm(model, body="panda_hand_tcp", task=task,
                  joints=[f"panda_joint{i}" for i in range(1, 8)], **kwargs)
    arm.scenario = "panda" if task == "pose" else "panda-position"
    return arm


#: name -> constructor (the registry lists these without importing Pinocchio)
PRESETS = {"panda": panda, "xarm7": xarm7, "ur5": ur5, "panda-mjcf": panda_mjcf}
