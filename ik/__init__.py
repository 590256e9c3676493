"""Controllers: the paper's inverses and fitted maps as a repeatable-IK API, and the Ritz map as a
task for mink (``ikgym.ik.mink``) and pink (``ikgym.ik.pink``), which need the ``peers`` extra.

The names load on first use (scipy.integrate, which the tracking needs, with RepeatableIK)."""

from typing import TYPE_CHECKING

from ..robots.lazy import attach

if TYPE_CHECKING:
    from .repeatable import RepeatableIK, extended_velocity

__getattr__, __dir__ = attach(__name__, {"RepeatableIK": "repeatable",
                                         "extended_velocity": "repeatable"})
__all__ = ["RepeatableIK", "extended_velocity"]
