"""The robots known by name: ``make_robot("planar3r")``, ``make_robot("puma560")``, and the URDF
presets ``panda``, ``xarm7``, ``ur5`` (constructing those needs the ``robots`` extra; listing the
names does not import Pinocchio)."""

from __future__ import annotations

from collections.abc import Callable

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


#: name -> constructor of every named robot
ROBOTS: dict[str, Callable[[], Manipulator]] = {"planar3r": planar3r, "puma560": Puma560,
                                                **PRESETS}


def make_robot(robot) -> Manipulator:
    """The robot of that name, or ``robot`` itself if it is already a Manipulator.

    >>> make_robot("puma560"), sorted(ROBOTS)
    (Puma560(), ['panda', 'panda-mjcf', 'planar3r', 'puma560', 'ur5', 'xarm7'])
    >>> make_robot("iiwa14")
    Traceback (most recent call last):
    ...
    ValueError: unknown robot 'iiwa14'; choose one of planar3r, puma560, panda, xarm7, ur5,
    panda-mjcf or pass a Manipulator
    """
    if isinstance(robot, Manipulator):
        return robot
    if not isinstance(robot, str) or robot not in ROBOTS:  # a list or dict too, not a TypeError
        raise ValueError(f"unknown robot {shown(robot)}; choose one of {', '.join(ROBOTS)} "
                         f"or pass a Manipulator")
    return ROBOTS[robot]()
