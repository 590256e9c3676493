"""The environment's arguments in groups a user sees apart: scenario, integrator, reward.

Each group is a small frozen dataclass, checked on construction. The envs accept them as the
keyword arguments ``scenario=``, ``integrator=`` and ``reward=``, or the same fields flat (the
original keyword arguments), never both for one group.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..robots.validation import (
    finite_number,
    finite_rows,
    non_negative,
    positive,
    positive_int,
    shown,
)

#: bounds of what one env may be asked to hold or run (the CLI's bounds, for the env API)
MAX_CYCLES, MAX_SUBSTEPS, MAX_DURATION, MAX_SEGMENT_TIME = 100_000, 10_000, 1e9, 1e6
MAX_NUM_ENVS = 1 << 20
#: most a joint angle may move in one step of a kinematic env (rad, 63 rad/s at dt = 0.05);
#: more ends the episode as diverged (the PUMA's base legitimately swings 1.5 rad in a step)
MAX_JOINT_STEP = np.pi


def boolean(value, name: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {shown(value)}")
    return bool(value)


def optional_point(value, name: str, size: int | None) -> tuple | None:
    """None, or ``size`` finite numbers as a tuple (hashable, so the dataclass stays frozen)."""
    if value is None:
        return None
    want = f"{size} finite numbers" if size is not None else "a 1-D list of finite numbers"
    return tuple(finite_rows(value, name, size, want, batched=False).tolist())


@dataclass(frozen=True)
class Scenario:
    """What the arm is asked to do: ``task`` ("reach", "cycle", "hold"), the start ``q0`` and
    ``target`` (reach; default the paper's), ``random_target`` (reach: y_d = k(q) for q drawn
    uniformly in (0.05, pi/2 - 0.05)^n at every reset), ``duration`` T [s] (reach and hold),
    ``cycles`` and ``segment_time`` [s] (cycle: the closed path A -> B -> C -> A), ``rest`` [s]
    (cycle: then held at A for 0, 1 or 2 legs; where a lag settles and drift stays)."""

    task: str = "reach"
    q0: tuple | None = None
    target: tuple | None = None
    random_target: bool = False
    duration: float = 15.0
    cycles: int = 3
    segment_time: float = 2.0
    rest: float = 0.0

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "q0", optional_point(self.q0, "q0", None))
        set_(self, "target", optional_point(self.target, "target", None))
        set_(self, "random_target", boolean(self.random_target, "random_target"))
        set_(self, "duration", positive(self.duration, "duration", MAX_DURATION))
        set_(self, "cycles", positive_int(self.cycles, "cycles", maximum=MAX_CYCLES))
        set_(self, "segment_time", positive(self.segment_time, "segment_time", MAX_SEGMENT_TIME))
        set_(self, "rest", non_negative(self.rest, "rest", MAX_DURATION))
        if abs(self.rest_legs * self.segment_time - self.rest) > 1e-9 * max(1.0, self.rest) \
                or self.rest_legs > 2:
            raise ValueError(f"rest = {self.rest:g} s must be 0, 1 or 2 legs of segment_time = "
                             f"{self.segment_time:g} s (a third leg would count as a cycle)")

    @property
    def rest_legs(self) -> int:
        """The legs held at A after the cycles."""
        return int(round(self.rest / self.segment_time))


@dataclass(frozen=True)
class Integrator:
    """How time advances: one env step is ``dt`` seconds, ``substeps`` classical RK4 steps
    (or pymunk steps for ``backend="pymunk"``)."""

    dt: float = 0.05
    substeps: int = 1

    def __post_init__(self):
        object.__setattr__(self, "dt", positive(self.dt, "dt"))
        object.__setattr__(self, "substeps",
                           positive_int(self.substeps, "substeps", maximum=MAX_SUBSTEPS))


@dataclass(frozen=True)
class Reward:
    """Per step ``-(w_error |e|^2 + w_leakage delta) dt``; ``-w_closure |q_end - q_start|^2``
    at the end of every closed cycle; ``singular`` (-100) when an episode ends on a singular or
    diverged state. Weights are finite and >= 0."""

    w_error: float = 1.0
    w_leakage: float = 0.1
    w_closure: float = 10.0
    singular: float = -100.0

    def __post_init__(self):
        for f in ("w_error", "w_leakage", "w_closure"):
            object.__setattr__(self, f, non_negative(getattr(self, f), f))
        object.__setattr__(self, "singular", finite_number(self.singular, "singular"))


def grouped(cls, given, flat: dict, defaults: dict | None = None):
    """The ``cls`` group from ``given`` (an instance or None) or from the matching entries of
    ``flat`` (removed from it); both at once is an error."""
    names = [f.name for f in fields(cls)]
    mine = {k: flat.pop(k) for k in names if k in flat}
    label = cls.__name__.lower()
    if given is not None:
        if not isinstance(given, cls):
            raise ValueError(f"{label} must be an ikgym.envs.{cls.__name__}, got "
                             f"{shown(given)}")
        if mine:
            raise ValueError(f"pass {', '.join(mine)} inside {label}=, not beside it")
        return given
    return cls(**{**(defaults or {}), **mine})
