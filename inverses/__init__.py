"""Jacobian inverses as pure, batched linear algebra on arrays (``(..., m, n)`` convention)."""

from .exceptions import InverseError, NotPositiveDefiniteError, SingularConfigurationError
from .extended import extended_jacobian, extended_jacobian_inverse
from .leakage import leakage, torque_null_space_projector, velocity_null_space_projector
from .null_space import null_space_basis
from .pseudo import (
    damped_least_squares,
    dynamically_consistent_inverse,
    pseudo_inverse,
    weighted_pseudo_inverse,
)

__all__ = [
    "InverseError",
    "NotPositiveDefiniteError",
    "SingularConfigurationError",
    "damped_least_squares",
    "dynamically_consistent_inverse",
    "extended_jacobian",
    "extended_jacobian_inverse",
    "leakage",
    "null_space_basis",
    "pseudo_inverse",
    "torque_null_space_projector",
    "velocity_null_space_projector",
    "weighted_pseudo_inverse",
]
