"""The one runner for protocol methods (:mod:`.method`): a method on a scenario or a closed path.

A continuous-time method runs inside the scenario's ikgym env as its inverse
(:class:`~.method.MethodInverse`): the env's RK4 integrator, reference, termination, leakage and
figures, the same as for the built-in inverses (``pinv`` through the protocol gives the built-in
``pinv`` row). A discrete-time method (``velocity`` takes ``dt=``; mink, pink) steps
q <- q + q' dt toward y_d(t + dt), with the task error ``|k(q) - y_d(t)|`` after the step and the
leakage of its J# at the state the step starts from (:func:`discrete_rollout`).

Every failure of a method (it raises, returns NaN or the wrong shape, passes ``time_limit``) ends
its run with ``<scenario>_failed`` naming the step and the reason; the bench goes on.
"""

from __future__ import annotations

import signal
import threading
import time
from contextlib import contextmanager
from typing import Any, cast

import numpy as np

from ...envs import ZeroPolicy
from ...envs.config import Integrator, Reward
from ...inverses import leakage
from ...robots import Manipulator, make_robot
from ...robots.validation import choice, positive
from ..paths.batch import fitting_box
from ..paths.closed import ClosedPath
from ..paths.path_env import PERIOD, make_path_env
from ..scenarios import SCENARIOS, STEPPED, Trace, make_env, metrics, paper_q0, paper_start, rollout
from .method import MethodFailure, MethodInverse, check_method, one_line, takes_dt

#: seconds one run of a method may take (``time_limit``), by default, and at most
TIME_LIMIT, MAX_TIME_LIMIT = 600.0, 86_400.0
#: joint-limit tolerance [rad] of ``limits_kept`` (a QP keeps q inside up to its precision)
LIMIT_TOL = 1e-9


@contextmanager
def time_limit(seconds: float):
    """A deadline (``time.monotonic()``) for the block; in the main thread SIGALRM also stops
    a method that never returns (a call that sleeps or loops)."""
    seconds = positive(seconds, "time_limit", MAX_TIME_LIMIT)
    deadline = time.monotonic() + seconds
    alarm = hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
    if alarm:
        def expired(signum, frame):
            raise MethodFailure(f"the run passed its time limit of {seconds:g} s")

        previous = signal.signal(signal.SIGALRM, expired)
        signal.setitimer(signal.ITIMER_REAL, seconds + 1.0)
    try:
        yield deadline
    finally:
        if alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)


def start(method, robot: Manipulator, q0, dt: float) -> None:
    """``method.reset(robot, q0[, dt=])`` where it has one (a failure is a MethodFailure)."""
    reset = getattr(method, "reset", None)
    if reset is None:
        return
    try:
        reset(robot, np.array(q0, dtype=float), **({"dt": dt} if takes_dt(reset) else {}))
    except Exception as err:
        raise MethodFailure(f"reset raised {one_line(err)}") from None


def not_applicable(method, scenario: str) -> str | None:
    """Why ``method`` does not run ``scenario``, or None."""
    declared = getattr(method, "scenarios", None)
    if isinstance(declared, str):
        declared = (declared,)
    if declared is not None and scenario not in declared:
        return f"the method runs {', '.join(declared)} only"
    if scenario.startswith("hold") and not (callable(getattr(method, "torque", None))
                                            or callable(getattr(method, "right_inverse", None))):
        return "the hold needs torque(q, qd, y_d, yd_dot, ydd) or right_inverse(q)"
    if takes_dt(method.velocity) and not scenario.startswith("hold") \
            and scenario not in STEPPED + ("path",):
        return f"a discrete-time method runs {', '.join(STEPPED)} and closed paths"
    return None


def discrete_rollout(inverse: MethodInverse, robot: Manipulator, q0, ref, dt: float,
                     cycle_time: float | None = None, cycles: int | None = None) -> Trace:
    """A discrete-time method's run along ``ref`` (y_d(t) -> (y_d, y_d'), ``ref.duration``):
    per step of dt, q <- q + q'(q, y_d(t + dt)) dt; a closed cycle ends every ``cycle_time``
    seconds, up to ``cycles`` of them (None: the reference is no cycle)."""
    t0 = time.perf_counter()
    weights = Reward()
    q, t, failure = np.array(q0, dtype=float), 0.0, None
    qs, ts, errors, deltas = [q.copy()], [0.0], [0.0], [0.0]
    closures: list[float] = []
    closed_at: list[int] = []
    errors[0] = float(np.linalg.norm(robot.forward(q) - ref(0.0)[0]))
    reward, cycle_start, steps = 0.0, q.copy(), int(round(ref.duration / dt))
    try:
        for k in range(steps):
            delta = float(leakage(robot.jacobian(q), robot.inertia(q), inverse.right_inverse(q)))
            t = (k + 1) * dt
            y_d, yd_dot = ref(t)
            q = q + inverse.velocity_of(q, y_d, yd_dot) * dt
            err = float(np.linalg.norm(robot.forward(q) - y_d))
            reward -= (weights.w_error * err**2 + weights.w_leakage * delta) * dt
            qs.append(q)
            ts.append(t)
            errors.append(err)
            deltas.append(delta)
            if cycle_time is not None and round(t / cycle_time, 9) % 1 == 0 \
                    and (cycles is None or len(closures) < cycles):
                closures.append(float(np.linalg.norm(q - cycle_start)))
                closed_at.append(k + 1)
                reward -= weights.w_closure * closures[-1] ** 2
                cycle_start = q.copy()
    except MethodFailure as err:
        failure = f"{err} at t = {ts[-1]:.4g} s"
    Q = np.array(qs)
    return Trace(t=np.array(ts), q=Q, task_error=np.array(errors), leakage=np.array(deltas),
                 ee_displacement=np.linalg.norm(robot.forward(Q) - robot.forward(Q[0]), axis=-1),
                 closures=np.array(closures), reward=reward, terminated=failure is not None,
                 singular=None, diverged=None, seconds=time.perf_counter() - t0,
                 failed=failure, closure_steps=np.array(closed_at, dtype=int))


def trace_of(method, arm: Manipulator, q0, limit: float, stepped=None, make=None) -> Trace:
    """The method's run from q0 within ``limit`` seconds: ``stepped`` (reference, dt, cycle
    time, cycles) for a discrete-time method, else in the env ``make(inverse)``. A
    MethodFailure before the first step (reset, or J# at q(0)) is raised; later ones end the
    trace."""
    with time_limit(limit) as deadline:
        if stepped is not None:
            ref, dt, cycle_time, cycles = stepped
            start(method, arm, q0, dt)
            return discrete_rollout(MethodInverse(method, arm, dt, deadline), arm, q0, ref, dt,
                                    cycle_time, cycles)
        inverse = MethodInverse(method, arm, None, deadline)
        env = make(inverse)
        inner = cast(Any, env.unwrapped)
        if takes_dt(method.velocity):  # its J# probed at the env's step
            inverse.dt = inner.dt
        start(method, arm, q0, inner.dt)
        try:
            return rollout(env, ZeroPolicy(inner.action_space, method.name),
                           stop=(MethodFailure,))
        finally:
            env.close()


def run_method(method, scenario: str, robot, quick: bool = False, cycles: int = 10,
               limit: float = TIME_LIMIT, rest: float = 0.0) -> tuple[dict, Trace | None]:
    """One (scenario, robot, method) unit of the paper suite: (figures, trace); the trace is
    None where the method does not apply or failed before its first step."""
    check_method(method)
    choice(scenario, "scenario", SCENARIOS)
    arm = make_robot(robot)
    why = not_applicable(method, scenario)
    if why:
        return {f"{scenario}_not_applicable": why}, None
    discrete = takes_dt(method.velocity) and scenario in STEPPED
    stepped = None
    if discrete:
        _, ref, dt = paper_start(scenario, arm, cycles, rest)
        stepped = (ref, dt, 3 * ref.segment_time if scenario == "cycle" else None, cycles)
    try:
        trace = trace_of(method, arm, paper_q0(scenario, arm), limit, stepped, lambda inverse:
                         make_env(scenario, arm, inverse, None, quick, cycles, rest,
                                  kernel="numpy"))
    except MethodFailure as err:
        return {f"{scenario}_failed": f"{err} at t = 0 s"}, None
    out = metrics(scenario, trace, rest > 0) if trace.t.size > 1 else {}
    if discrete and trace.t.size > 1 and scenario == "cycle":  # the part of drift that is lag
        rested = rest > 0 and trace.closures.size > 0 and not trace.terminated
        end = trace.closure_steps[-1] if rested else -1
        out["cycle_end_task_error"] = float(trace.task_error[end])
    if not discrete:
        out[f"{scenario}_engine"] = "numpy"  # an outside method runs on the numpy path
    limits = getattr(method, "joint_limits", None)
    if discrete and limits is not None:
        lo, hi = limits
        out[f"{scenario}_limits_kept"] = bool(np.all((trace.q >= lo - LIMIT_TOL)
                                                      & (trace.q <= hi + LIMIT_TOL)))
    for kind in ("singular", "diverged", "failed"):
        if getattr(trace, kind):
            out[f"{scenario}_{kind}"] = getattr(trace, kind)
    return out, trace


def run_path(method, robot, path, cycles: int, limit: float = TIME_LIMIT) -> dict:
    """One (method, closed path) unit of the held-out suite, the fields of the held-out study's
    units (:func:`ikgym.benchmarks.rl.heldout.score_unit`): mean leakage over the steps, the
    drift ``|q(T) - q(0)|`` after ``cycles`` cycles, the cycles completed, the first cycle's
    closure, whether it stopped singular or diverged, whether it left the fitting box, and
    ``failed`` (why the method stopped the run, or None)."""
    check_method(method)
    arm = make_robot(robot)
    p = path if isinstance(path, ClosedPath) else ClosedPath.from_dict(path)
    why = not_applicable(method, "path")
    if why:
        return {"not_applicable": why}
    dt = Integrator().dt
    stepped = ((p.reference(cycles, PERIOD), dt, PERIOD, cycles) if takes_dt(method.velocity)
               else None)
    try:
        trace = trace_of(method, arm, np.array(p.q0), limit, stepped, lambda inverse:
                         make_path_env(arm, inverse=inverse, path=p, cycles=cycles,
                                       kernel="numpy"))
    except MethodFailure as err:
        return {"leakage": None, "drift_K": None, "cycles": 0, "closure_1": None,
                "singular": False, "margin": None, "leaves_box": False, "z": None,
                "failed": f"{err} at t = 0 s", "seconds": 0.0}
    return path_unit(trace, robot)


def path_unit(trace: Trace, robot) -> dict:
    """The held-out unit of a closed-path run's trace (:func:`run_path`)."""
    box = fitting_box(robot)
    return {"leakage": float(np.mean(trace.leakage[1:])) if trace.t.size > 1 else None,
            "drift_K": float(np.linalg.norm(trace.q[-1] - trace.q[0])),
            "cycles": int(trace.closures.size),
            "closure_1": float(trace.closures[0]) if trace.closures.size else None,
            "singular": trace.singular is not None or trace.diverged is not None,
            "margin": None,
            "leaves_box": bool(np.any((trace.q < np.asarray(box.lo))
                                      | (trace.q > np.asarray(box.hi)))),
            "z": None, "failed": trace.failed, "seconds": trace.seconds}
