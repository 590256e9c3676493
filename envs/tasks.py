"""Task-space references y_d(t) of the paper's experiments (Sections 5.2 and 5.3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..robots import Manipulator, Puma560
from . import scenarios_panda

#: the tasks of the kinematic envs and of the dynamic envs (hold needs the dynamics)
KINEMATIC_TASKS = ("reach", "cycle")
DYNAMIC_TASKS = ("reach", "cycle", "hold")
TASKS = DYNAMIC_TASKS  #: every task of some env

#: Section 5.2 IK runs: q(0) and y_d (gamma = 0.5, T = 15 s)
REACH = {
    "planar3r": ((np.pi / 6, np.pi / 2, np.pi / 3), (0.0, 1.6)),
    "puma560": ((np.pi / 2, np.pi / 2, np.pi / 2, 0.0), (-0.13, 0.2, np.pi / 3)),
}
#: Section 5.3 repeatability: the closed path A -> B -> C -> A is k of these configurations
#: (for the PUMA, whose closed path the paper does not give, an equivalent triangle in the box).
CYCLE = {
    "planar3r": ((np.pi / 2, np.pi / 4, 0.0), (np.pi / 4, np.pi / 2, np.pi / 3),
                 (np.pi / 3, np.pi / 4, np.pi / 4)),
    # chosen inside (0, pi/2)^4 and clear of the Ritz map's extended singularity (where
    # r2 / r3 = c2 / c3); wider triangles in the box make the EJ run into it
    "puma560": ((1.2, 1.2, 1.2, 0.0), (1.0, 1.4, 1.3, 0.5), (1.4, 1.3, 1.0, 1.0)),
}
#: Section 5.3 dynamic consistency: the null-space torque Gamma_0 = 2 (q - q_ref), as printed
#: for the 3R (2(q1 - pi/2), 2(q2 + pi/6), 2(q3 - pi/2)); the PUMA's is the same pattern.
HOLD_Q_REF = {
    "planar3r": (np.pi / 2, -np.pi / 6, np.pi / 2),
    "puma560": (np.pi / 2, -np.pi / 6, np.pi / 2, 0.0),
}
HOLD_GAIN = 2.0
# the Panda's scenarios (data in scenarios_panda; the URDF presets name them by robot.scenario)
REACH.update(scenarios_panda.REACH)
CYCLE.update(scenarios_panda.CYCLE)
HOLD_Q_REF.update(scenarios_panda.HOLD)


def robot_key(robot: Manipulator) -> str:
    """``"puma560"`` or ``"planar3r"`` (any 3-link planar arm uses the 3R's scenarios), or the
    scenario a URDF preset names (``robot.scenario``, e.g. ``"panda"``)."""
    scenario = getattr(robot, "scenario", None)
    if scenario in REACH:
        return scenario
    if isinstance(robot, Puma560):
        return "puma560"
    if robot.n == 3 and robot.m == 2:
        return "planar3r"
    raise ValueError(f"no paper scenario for {robot!r}; pass q0 and target explicitly")


def smoothstep(tau):
    """s(tau) = 3 tau^2 - 2 tau^3 and s'(tau): rest-to-rest time scaling on [0, 1]."""
    return tau * tau * (3 - 2 * tau), 6 * tau * (1 - tau)


@dataclass(frozen=True)
class Reference:
    """A piecewise path through ``waypoints`` (W, m), ``segment_time`` per leg, rest to rest;
    with one waypoint it is a constant target held for ``duration``."""

    waypoints: np.ndarray
    segment_time: float
    duration: float

    @classmethod
    def constant(cls, y_d, duration: float) -> Reference:
        return cls(np.atleast_2d(np.asarray(y_d, dtype=float)), duration, duration)

    @classmethod
    def cycle(cls, corners, cycles: int, segment_time: float, rest_legs: int = 0) -> Reference:
        """``cycles`` closed loops through ``corners``, then ``rest_legs`` legs held at the
        first corner (where the joints' lag settles and their drift stays)."""
        pts = np.asarray(corners, dtype=float)
        loop = np.concatenate([np.tile(pts, (cycles, 1)), np.repeat(pts[:1], 1 + rest_legs, 0)])
        return cls(loop, segment_time, segment_time * (len(loop) - 1))

    @property
    def legs(self) -> int:
        return max(len(self.waypoints) - 1, 0)

    def __call__(self, t):
        """y_d(t) and its rate y_d'(t); batched: ``waypoints`` (N, W, m) and t (N,)."""
        return evaluate(self.waypoints, self.segment_time, t)


def evaluate(waypoints: np.ndarray, segment_time: float, t):
    """The reference through ``waypoints`` (..., W, m) at times t (...): y_d and y_d'."""
    legs = waypoints.shape[-2] - 1
    if legs == 0:
        return waypoints[..., 0, :], np.zeros(waypoints[..., 0, :].shape)
    t = np.asarray(t, dtype=float)
    i = np.minimum((t // segment_time).astype(int), legs - 1)
    tau = np.clip(t / segment_time - i, 0.0, 1.0)[..., None]
    s, ds = smoothstep(tau)
    if waypoints.ndim == 2:
        a, b = waypoints[i], waypoints[i + 1]
    else:
        a = np.take_along_axis(waypoints, i[..., None, None], axis=-2)[..., 0, :]
        b = np.take_along_axis(waypoints, i[..., None, None] + 1, axis=-2)[..., 0, :]
    return a + (b - a) * s, (b - a) * ds / segment_time
