"""Manipulator models: kinematics k(q), J(q) and dynamics M(q), C(q, q')q', D(q)."""

from typing import TYPE_CHECKING

from .lazy import attach

if TYPE_CHECKING:  # the names below, for the type checker; at run time they load on first use
    from .base import Manipulator, Terms
    from .extras import MissingExtra, require_extra
    from .mjcf import MjcfArm
    from .planar import PlanarArm
    from .presets import panda, ur5, xarm7
    from .puma560 import Puma560
    from .registry import ROBOTS, make_robot, planar3r
    from .urdf import UrdfArm
    from .validation import positive_int

__getattr__, __dir__ = attach(__name__, {
    "Manipulator": "base", "Terms": "base", "MissingExtra": "extras", "require_extra": "extras",
    "MjcfArm": "mjcf",
    "PlanarArm": "planar", "panda": "presets", "ur5": "presets", "xarm7": "presets",
    "Puma560": "puma560", "ROBOTS": "registry", "make_robot": "registry", "planar3r": "registry",
    "UrdfArm": "urdf", "positive_int": "validation",
})
__all__ = ["ROBOTS", "Manipulator", "MissingExtra", "MjcfArm", "PlanarArm", "Puma560", "Terms",
           "UrdfArm", "make_robot", "panda", "planar3r", "positive_int", "require_extra", "ur5",
           "xarm7"]
