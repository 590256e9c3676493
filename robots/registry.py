"""The robots known by name: ``make_robot("planar3r")``, ``make_robot("puma560")``, their
model-mismatch variants ``planar3r-mismatch`` and ``puma560-mismatch`` (same kinematics, other
dynamics: :mod:`~.mismatch`), and the URDF presets ``panda``, ``xarm7``, ``ur5`` (constructing
those needs the ``robots`` extra; listing the names does not import Pinocchio)."""

from __future__ import annotations

from collections.abc import Callable

from . import mismatch
from .base import Manipulator
from .planar import PlanarArm
from .presets import PRESETS
from .puma560 import Puma560
from .validation import shown


def planar3r(**kwargs) -> PlanarArm:
    """The paper's planar 3R: unit lengths and masses (the reading that reproduces eq. (22)).

    >>> planar3r()
    PlanarArm(lengths=[1.0, 1.0, 1.0], masses=[1.0, 1.0, 1.0], gravity=9.81)
    >>> planar3r(gravity=0.0).g
    0.0
    """
    return PlanarArm(**{"lengths": (1.0, 1.0, 1.0), "masses": (1.0, 1.0, 1.0), **kwargs})


def planar3r_mismatch() -> PlanarArm:
    """The planar 3R as the true plant of the model-mismatch condition: the kinematics of
    :func:`planar3r`, link masses times :data:`~.mismatch.PLANAR3R_MASS_SCALE` (the rods'
    inertias follow) and a point mass :data:`~.mismatch.PLANAR3R_PAYLOAD` at the hand.

    >>> planar3r_mismatch()
    PlanarArm(lengths=[1.0, 1.0, 1.0], masses=[1.3, 0.8, 1.2], gravity=9.81, payload=0.5)
    """
    nominal = planar3r()
    return PlanarArm(nominal.lengths, nominal.masses * mismatch.PLANAR3R_MASS_SCALE, nominal.g,
                     payload=mismatch.PLANAR3R_PAYLOAD)


def puma560_mismatch() -> Puma560:
    """The PUMA 560 as the true plant of the model-mismatch condition: the printed kinematics,
    the inertia and gravity of :data:`~.mismatch.PUMA_MISMATCH_INERTIA` and
    :data:`~.mismatch.PUMA_MISMATCH_GRAVITY` (bodies scaled by
    :data:`~.mismatch.PUMA_LINK_SCALE`, a :data:`~.mismatch.PUMA_PAYLOAD` kg point mass at the
    wrist centre).

    >>> robot = puma560_mismatch()
    >>> robot.printed, float(robot.inertia([0.0, 0.0, 0.0, 0.0])[2, 2])
    (False, 1.411226)
    """
    return Puma560(inertia=mismatch.PUMA_MISMATCH_INERTIA, gravity=mismatch.PUMA_MISMATCH_GRAVITY)


#: name -> constructor of every named robot
ROBOTS: dict[str, Callable[[], Manipulator]] = {
    "planar3r": planar3r, "puma560": Puma560, "planar3r-mismatch": planar3r_mismatch,
    "puma560-mismatch": puma560_mismatch, **PRESETS}


def make_robot(robot) -> Manipulator:
    """The robot of that name, or ``robot`` itself if it is already a Manipulator.

    >>> make_robot("puma560"), sorted(ROBOTS)
    (Puma560(), ['panda', 'panda-mjcf', 'planar3r', 'planar3r-mismatch', 'puma560',
                 'puma560-mismatch', 'ur5', 'xarm7'])
    >>> make_robot("iiwa14")
    Traceback (most recent call last):
    ...
    ValueError: unknown robot 'iiwa14'; choose one of planar3r, puma560, planar3r-mismatch,
    puma560-mismatch, panda, xarm7, ur5, panda-mjcf or pass a Manipulator
    """
    if isinstance(robot, Manipulator):
        return robot
    if not isinstance(robot, str) or robot not in ROBOTS:  # a list or dict too, not a TypeError
        raise ValueError(f"unknown robot {shown(robot)}; choose one of {', '.join(ROBOTS)} "
                         f"or pass a Manipulator")
    return ROBOTS[robot]()
