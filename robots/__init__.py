"""Manipulator models: kinematics k(q), J(q) and dynamics M(q), C(q, q')q', D(q)."""

from .base import Manipulator, Terms
from .extras import MissingExtra, require_extra
from .planar import PlanarArm
from .presets import panda, ur5, xarm7
from .puma560 import Puma560
from .registry import ROBOTS, make_robot, planar3r
from .urdf import UrdfArm
from .validation import positive_int

__all__ = ["ROBOTS", "Manipulator", "MissingExtra", "PlanarArm", "Puma560", "Terms", "UrdfArm",
           "make_robot", "panda", "planar3r", "positive_int", "require_extra", "ur5", "xarm7"]
