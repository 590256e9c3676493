"""The field's IK solvers as leaderboard methods: mink and pink, with a posture task, with the
posture in the frame task's null space (``mink+nullspace``, ``pink+nullspace``) or with the Ritz
map as an equality constraint (``mink+ritz``, ``pink+ritz``), on the kinematic scenarios.

Each is a protocol method (:class:`PeerSolver`, a discrete-time ``velocity(q, y_d, yd_dot,
dt)``: one QP per step toward y_d(t + dt), the libraries' convention), scored by the one runner
(:mod:`ikgym.benchmarks.protocol.runner`) with the env's data (:mod:`ikgym.envs.tasks`: q(0), the
reference, dt, duration, K cycles of three legs) and the same figures
(:func:`ikgym.benchmarks.scenarios.metrics`): the leakage delta of the solver's effective right
inverse probed at the state the step starts from (:meth:`ikgym.ik.peers.PeerIK.right_inverse`).
A run the solver cannot finish (QP infeasible, a robot it cannot load, the extra missing) is a
row with ``<scenario>_failed`` saying why; ``<scenario>_limits_kept`` says whether every joint
stayed in its limits; ``cycle_end_task_error`` is |k(q) - y_d| at the end of the K cycles (with
h held exactly, the ``+ritz`` rows' drift is J^E# of it: task lag, not null-space drift).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..ik import RepeatableIK
from ..ik.peers import urdf_twin
from .methods import ProtocolRow
from .scenarios import paper_start

#: the scenarios the peers run (the kinematic ones) and the bench's robots they load
PEER_SCENARIOS = ("ik", "cycle")
PEER_ROBOTS = ("planar3r", "panda")


class PeerSolver:
    """A peer library's IK as a protocol method: at ``reset`` it builds the library's
    :class:`~ikgym.ik.peers.PeerIK` for the run (``limits``: (lower, upper) instead of the
    URDF's), then each ``velocity`` is one QP toward the target."""

    scenarios = PEER_SCENARIOS + ("path",)

    def __init__(self, name: str, library: str, ritz_map=None, limits=None,
                 posture: str = "plain"):
        self.name, self.library, self.ritz_map, self.limits = name, library, ritz_map, limits
        self.posture = posture
        self.solver: Any = None  #: the library's PeerIK, made at reset
        self.joint_limits = None  #: the limits the solver enforces, known after reset

    def reset(self, robot, q0, dt: float) -> None:
        self.solver = peer_solver(self.library, robot, dt, q0, self.ritz_map, self.limits,
                                  self.posture)
        self.joint_limits = self.solver.joint_limits

    def velocity(self, q, y_d, yd_dot, dt: float):
        return self.solver.velocity(q, y_d)

    def right_inverse(self, q):
        return self.solver.right_inverse(q)


@dataclass(frozen=True)
class PeerMethod(ProtocolRow):
    """A peer library's IK (``library``: "mink" or "pink"); ``inverse="ej"`` with a basis: the
    Ritz map (the ``ej-ritz`` fit) as an equality constraint instead of the posture task. It runs
    on ``robots`` (not the PUMA, whose task is no frame task: :func:`ikgym.ik.peers.urdf_twin`)
    and the kinematic ``scenarios``."""

    library: str = "mink"
    scenarios: tuple | None = PEER_SCENARIOS
    robots: tuple = PEER_ROBOTS
    posture: str = "plain"  #: without a map: "plain" or "null-space" (ikgym.ik.peers.POSTURES)

    def make(self, ritz_map=None, limits=None) -> PeerSolver:
        return PeerSolver(self.name, self.library, ritz_map, limits, self.posture)


PEERS = {
    m.name: m
    for m in (
        PeerMethod("mink", "-", library="mink"),
        PeerMethod("pink", "-", library="pink"),
        PeerMethod("mink+nullspace", "-", library="mink", posture="null-space"),
        PeerMethod("pink+nullspace", "-", library="pink", posture="null-space"),
        PeerMethod("mink+ritz", "ej", "linear", library="mink"),
        PeerMethod("pink+ritz", "ej", "linear", library="pink"),
    )
}


def peer_solver(library: str, robot, dt: float, q0, ritz_map, limits=None,
                posture: str = "plain"):
    """The library's :class:`~ikgym.ik.peers.PeerIK` (MissingExtra names the peers extra)."""
    if library == "mink":
        from ..ik.mink import MinkIK

        return MinkIK(robot, dt, q0=q0, ritz_map=ritz_map, limits=limits, posture=posture)
    if library == "pink":
        from ..ik.pink import PinkIK

        return PinkIK(robot, dt, q0=q0, ritz_map=ritz_map, limits=limits, posture=posture)
    raise ValueError(f"unknown peer library {library!r}; choose mink or pink")


def inner_limit(robot, ritz_map, cut: float = 0.3):
    """(j, (lower, upper), q_ej): the URDF's joint limits with joint j's moved inside the path
    of the extended Jacobian on one cycle (q_ej, :class:`ikgym.ik.RepeatableIK` at the env's dt):
    j has the widest excursion from q(0) of that path, its limit on that side set ``cut`` of
    the joint's span inside."""
    limits = urdf_twin(robot)[0].joint_limits
    if limits is None:
        raise ValueError(f"{robot!r} has no joint limits")
    q0, ref, dt = paper_start("cycle", robot, 1)
    q = RepeatableIK(robot, ritz_map).track(q0, ref, np.arange(0.0, ref.duration + 1e-9, dt))
    lo, hi = (b.copy() for b in limits)
    up, down = q.max(0) - q0, q0 - q.min(0)
    j = int(np.argmax(np.maximum(up, down)))
    span = q[:, j].max() - q[:, j].min()
    if up[j] >= down[j]:
        hi[j] = q[:, j].max() - cut * span
    else:
        lo[j] = q[:, j].min() + cut * span
    return j, (lo, hi), q
