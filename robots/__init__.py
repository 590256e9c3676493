"""Manipulator models: kinematics k(q), J(q) and dynamics M(q), C(q, q')q', D(q)."""

from .base import Manipulator
from .extras import MissingExtra, require_extra
from .planar import PlanarArm
from .puma560 import Puma560
from .registry import ROBOTS, make_robot, planar3r

__all__ = ["ROBOTS", "Manipulator", "MissingExtra", "PlanarArm", "Puma560", "make_robot",
           "planar3r", "require_extra"]
