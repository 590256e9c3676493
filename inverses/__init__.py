"""Jacobian inverses as pure, batched linear algebra on arrays (``(..., m, n)`` convention)."""

from .checks import CONDITION_FLOOR, RCOND, conditioning, full_row_rank, regular_mask
from .exceptions import InverseError, NotPositiveDefiniteError, SingularConfigurationError
from .extended import extended_jacobian, extended_jacobian_inverse
from .leakage import leakage, torque_null_space_projector, velocity_null_space_projector
from .null_space import (
    ORIENTATIONS,
    DCFrame,
    aligned_to,
    dynamically_consistent_frame,
    null_space_basis,
)
from .pseudo import (
    damped_least_squares,
    dynamically_consistent_inverse,
    pseudo_inverse,
    weighted_pseudo_inverse,
)
from .small import transpose

__all__ = [
    "CONDITION_FLOOR",
    "ORIENTATIONS",
    "RCOND",
    "DCFrame",
    "InverseError",
    "NotPositiveDefiniteError",
    "SingularConfigurationError",
    "aligned_to",
    "conditioning",
    "damped_least_squares",
    "dynamically_consistent_frame",
    "dynamically_consistent_inverse",
    "extended_jacobian",
    "extended_jacobian_inverse",
    "full_row_rank",
    "leakage",
    "null_space_basis",
    "pseudo_inverse",
    "regular_mask",
    "torque_null_space_projector",
    "transpose",
    "velocity_null_space_projector",
    "weighted_pseudo_inverse",
]
