"""Controllers: the paper's inverses and fitted maps as a repeatable-IK API, and the Ritz map as a
task for mink (``ikgym.ik.mink``) and pink (``ikgym.ik.pink``), which need the ``peers`` extra."""

from .repeatable import RepeatableIK, extended_velocity

__all__ = ["RepeatableIK", "extended_velocity"]
