"""The field's IK solvers as leaderboard methods: mink and pink, with a posture task or with the
Ritz map as an equality constraint (``mink+ritz``, ``pink+ritz``), on the kinematic scenarios.

They are no inverse of the env, so they run the env's scenario themselves, with the env's data
(:mod:`ikgym.envs.tasks`: q(0), the reference, dt, duration, K cycles of three legs) and the same
figures (:func:`ikgym.benchmarks.scenarios.metrics`). Per step of dt: the solver's velocity
toward y_d(t + dt) (dead-beat frame task, the libraries' convention), q <- q + q' dt; the task
error |k(q) - y_d(t)| after the step; the leakage delta of the solver's effective right inverse
probed at the state the step starts from (:meth:`ikgym.ik.peers.PeerIK.right_inverse`). A run the
solver cannot finish (QP infeasible, a robot it cannot load, the extra missing) is a row with
``<scenario>_failed`` saying why; ``<scenario>_limits_kept`` says whether every joint stayed in
its limits; ``cycle_end_task_error`` is |k(q) - y_d| at the end of the K cycles (with h held
exactly, the ``+ritz`` rows' drift is J^E# of it: task lag, not null-space drift).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..envs.config import Integrator, Reward, Scenario
from ..envs.tasks import CYCLE, REACH, Reference, robot_key
from ..ik import RepeatableIK
from ..ik.peers import urdf_twin
from ..inverses import leakage
from ..robots import MissingExtra, make_robot
from .methods import Method
from .scenarios import Trace, metrics

#: the scenarios the peers run (the kinematic ones) and the bench's robots they load
PEER_SCENARIOS = ("ik", "cycle")
PEER_ROBOTS = ("planar3r", "panda")
#: joint-limit tolerance [rad] of ``limits_kept`` (the QP keeps q inside up to its precision)
LIMIT_TOL = 1e-9


@dataclass(frozen=True)
class PeerMethod(Method):
    """A peer library's IK (``library``: "mink" or "pink"); ``inverse="ej"`` with a basis: the
    Ritz map (the ``ej-ritz`` fit) as an equality constraint instead of the posture task. It runs
    on ``robots`` (not the PUMA, whose task is no frame task: :func:`ikgym.ik.peers.urdf_twin`)
    and the kinematic ``scenarios``."""

    library: str = "mink"
    scenarios: tuple = PEER_SCENARIOS
    robots: tuple = PEER_ROBOTS


PEERS = {
    m.name: m
    for m in (
        PeerMethod("mink", "-", library="mink"),
        PeerMethod("pink", "-", library="pink"),
        PeerMethod("mink+ritz", "ej", "linear", library="mink"),
        PeerMethod("pink+ritz", "ej", "linear", library="pink"),
    )
}


def peer_solver(library: str, robot, dt: float, q0, ritz_map, limits=None):
    """The library's :class:`~ikgym.ik.peers.PeerIK` (MissingExtra names the peers extra)."""
    if library == "mink":
        from ..ik.mink import MinkIK

        return MinkIK(robot, dt, q0=q0, ritz_map=ritz_map, limits=limits)
    if library == "pink":
        from ..ik.pink import PinkIK

        return PinkIK(robot, dt, q0=q0, ritz_map=ritz_map, limits=limits)
    raise ValueError(f"unknown peer library {library!r}; choose mink or pink")


def _scenario(scenario: str, robot, cycles: int):
    """q(0), the reference and dt of the env's ``scenario`` for ``robot``."""
    sc, dt = Scenario(), Integrator().dt
    key = robot_key(robot)
    if scenario == "ik":
        q0, y_d = REACH[key]
        return np.array(q0, dtype=float), Reference.constant(y_d, sc.duration), dt
    if scenario == "cycle":
        corners = np.array(CYCLE[key], dtype=float)
        return corners[0], Reference.cycle(robot.forward(corners), cycles, sc.segment_time), dt
    raise ValueError(f"the peers run the scenarios {', '.join(PEER_SCENARIOS)}, not {scenario!r}")


def inner_limit(robot, ritz_map, cut: float = 0.3):
    """(j, (lower, upper), q_ej): the URDF's joint limits with joint j's moved inside the path
    of the extended Jacobian on one cycle (q_ej, :class:`ikgym.ik.RepeatableIK` at the env's dt):
    j has the widest excursion from q(0) of that path, its limit on that side set ``cut`` of
    the joint's span inside."""
    limits = urdf_twin(robot)[0].joint_limits
    if limits is None:
        raise ValueError(f"{robot!r} has no joint limits")
    q0, ref, dt = _scenario("cycle", robot, 1)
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


def rollout_peer(scenario: str, robot, method: PeerMethod, ritz_map, cycles: int,
                 limits=None):
    """One run: (Trace, why it stopped early or None, whether the joint limits were kept);
    ``limits`` (lower, upper) replace the URDF's joint limits."""
    t0 = time.perf_counter()
    q0, ref, dt = _scenario(scenario, robot, cycles)
    weights = Reward()
    q, t, failure = q0.copy(), 0.0, None
    qs, ts, errors, deltas, closures = [q0], [0.0], [0.0], [0.0], []
    errors[0] = float(np.linalg.norm(robot.forward(q0) - ref(0.0)[0]))
    reward, cycle_start, steps = 0.0, q0.copy(), int(round(ref.duration / dt))
    legs_per_cycle = 3
    try:
        solver = peer_solver(method.library, robot, dt, q0, ritz_map, limits)
        lo, hi = solver.joint_limits
        for k in range(steps):
            X = solver.right_inverse(q)
            delta = float(leakage(robot.jacobian(q), robot.inertia(q), X))
            t = (k + 1) * dt
            y_d = ref(t)[0]
            q = q + solver.velocity(q, y_d) * dt
            err = float(np.linalg.norm(robot.forward(q) - y_d))
            reward -= (weights.w_error * err**2 + weights.w_leakage * delta) * dt
            qs.append(q)
            ts.append(t)
            errors.append(err)
            deltas.append(delta)
            if ref.legs > 1 and round(t / ref.segment_time, 9) % legs_per_cycle == 0:
                closures.append(float(np.linalg.norm(q - cycle_start)))
                reward -= weights.w_closure * closures[-1] ** 2
                cycle_start = q.copy()
    except (ValueError, RuntimeError, MissingExtra) as err:  # PeerFailure is a RuntimeError
        failure = str(err)
        lo = hi = None
    Q = np.array(qs)
    kept = None if lo is None else bool(np.all((Q >= lo - LIMIT_TOL) & (Q <= hi + LIMIT_TOL)))
    trace = Trace(t=np.array(ts), q=Q, task_error=np.array(errors), leakage=np.array(deltas),
                  ee_displacement=np.linalg.norm(robot.forward(Q) - robot.forward(q0), axis=-1),
                  closures=np.array(closures), reward=reward, terminated=failure is not None,
                  singular=None, diverged=None, seconds=time.perf_counter() - t0)
    return trace, failure, kept


def run_peer(scenario: str, robot: str, method: PeerMethod, ritz_map, quick: bool,
             cycles: int, seed: int):
    """One (scenario, robot, peer) unit: (metrics, trace), as
    :func:`ikgym.benchmarks.scenarios.run_scenario` (deterministic: ``seed`` and ``quick`` do
    not change it). Picklable for process pools."""
    arm = make_robot(robot)
    trace, failure, kept = rollout_peer(scenario, arm, method, ritz_map, cycles)
    out = metrics(scenario, trace) if trace.t.size > 1 else {}
    if scenario == "cycle" and trace.t.size > 1:  # the part of the drift that is task lag
        out["cycle_end_task_error"] = float(trace.task_error[-1])
    if kept is not None:
        out[f"{scenario}_limits_kept"] = kept
    if failure:
        out[f"{scenario}_failed"] = failure
    return out, trace
