"""Manipulator models: kinematics k(q), J(q) and dynamics M(q), C(q, q')q', D(q)."""

from .base import Manipulator
from .planar import PlanarArm
from .puma560 import Puma560

__all__ = ["Manipulator", "PlanarArm", "Puma560", "planar3r"]


def planar3r(**kwargs) -> PlanarArm:
    """The paper's planar 3R: unit lengths and masses (the reading that reproduces eq. (22))."""
    return PlanarArm(**{"lengths": (1.0, 1.0, 1.0), "masses": (1.0, 1.0, 1.0), **kwargs})
