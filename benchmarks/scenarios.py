"""The paper's experiments as scenarios, each one rollout of a method's policy in an ikgym env.

1. ``ik``: the IK run of Section 5.2 (Figs. 3-12) in the kinematic env, task "reach".
2. ``cycle``: repeatability (Section 5.3, Figs. 13-14), K closed cycles A -> B -> C -> A.
3. ``hold``: dynamic consistency (Section 5.3, Figs. 15-17) in the dynamic env, task "hold";
   for the 3R also on the pymunk backend (``hold-pymunk``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..envs import DynamicEnv, KinematicEnv
from ..envs.config import Integrator, Scenario
from ..envs.scenarios_panda import HOLD_KWARGS
from ..envs.tasks import CYCLE, REACH, Reference, robot_key
from ..robots import make_robot
from .methods import Method

#: every scenario, in run order (``hold-pymunk`` for the 3R only: see ``scenarios_for``)
SCENARIOS = ("ik", "cycle", "hold", "hold-pymunk")
#: the scenarios a discrete-time method runs as steps toward y_d(t + dt)
STEPPED = ("ik", "cycle")


def paper_q0(scenario: str, robot) -> np.ndarray:
    """q(0) of ``scenario`` for ``robot``: corner A of the closed path, else the IK run's."""
    key = robot_key(robot)
    return np.array(CYCLE[key][0] if scenario == "cycle" else REACH[key][0], dtype=float)


def paper_start(scenario: str, robot, cycles: int, rest: float = 0.0):
    """q(0), the reference and dt of the env's kinematic ``scenario`` for ``robot`` (``rest``
    seconds at A after the cycles)."""
    sc, dt = Scenario(), Integrator().dt
    key = robot_key(robot)
    if scenario == "ik":
        q0, y_d = REACH[key]
        return np.array(q0, dtype=float), Reference.constant(y_d, sc.duration), dt
    if scenario == "cycle":
        corners = np.array(CYCLE[key], dtype=float)
        legs = Scenario(segment_time=sc.segment_time, rest=rest).rest_legs
        return corners[0], Reference.cycle(robot.forward(corners), cycles, sc.segment_time,
                                           legs), dt
    raise ValueError(f"a discrete-time method runs {', '.join(STEPPED)}, not {scenario!r}")


def scenarios_for(robot: str) -> tuple[str, ...]:
    """The scenarios a robot runs: all for the 3R, no pymunk hold for the PUMA."""
    return tuple(s for s in SCENARIOS if robot == "planar3r" or s != "hold-pymunk")


@dataclass(frozen=True)
class Trace:
    """What one rollout recorded, step by step (index 0 is the reset state)."""

    t: np.ndarray
    q: np.ndarray
    task_error: np.ndarray
    leakage: np.ndarray
    ee_displacement: np.ndarray
    closures: np.ndarray  #: closure_error at the end of each completed cycle
    reward: float
    terminated: bool
    singular: str | None  #: why the episode ended at a singular configuration (the env's message)
    diverged: str | None  #: why the episode ended with a diverged motion (the env's message)
    seconds: float
    failed: str | None = None  #: why the method stopped the run (raised, non-finite, too slow)
    closure_steps: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  #: their steps


def rollout(env, policy, seed: int = 0, stop: tuple = ()) -> Trace:
    """Run one episode with ``policy.predict(obs, deterministic=True)`` and keep the infos; an
    exception of the types ``stop`` raised by a step ends the trace there (``failed`` says
    why)."""
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed)
    infos, closures, total, terminated, failed = [info], [], 0.0, False, None
    steps: list[int] = []
    while True:
        action, _ = policy.predict(obs, deterministic=True)
        try:
            obs, reward, terminated, truncated, info = env.step(action)
        except stop as err:
            failed, terminated = f"{err} at t = {infos[-1]['t']:.4g} s", True
            break
        infos.append(info)
        total += reward
        if "closure_error" in info:
            closures.append(info["closure_error"])
            steps.append(len(infos) - 1)
        if terminated or truncated:
            break

    def col(key):
        return np.array([i[key] for i in infos])

    return Trace(t=col("t"), q=col("q"), task_error=col("task_error"), leakage=col("leakage"),
                 ee_displacement=col("ee_displacement"), closures=np.array(closures),
                 reward=total, terminated=bool(terminated),
                 singular=info.get("singular"), diverged=info.get("diverged"),
                 seconds=time.perf_counter() - t0, failed=failed,
                 closure_steps=np.array(steps, dtype=int))


def make_env(scenario: str, robot, inverse, ritz_map, quick: bool, cycles: int,
             rest: float = 0.0, **env_kwargs):
    """The env of ``scenario`` for ``inverse`` (a name or an :class:`~ikgym.envs.Inverse`);
    ``rest``: seconds held at A after the cycles (:meth:`metrics`)."""
    # the compiled engine (envs/compiled.py), the envs' own step; the numpy functions stay the
    # reference it is tested against (the leaderboards were re-baselined on it)
    common = {"inverse": inverse, "ritz_map": ritz_map, **env_kwargs}
    if scenario == "ik":
        return KinematicEnv(robot, task="reach", **common)
    if scenario == "cycle":
        return KinematicEnv(robot, task="cycle", cycles=cycles, rest=rest, **common)
    backend = "pymunk" if scenario == "hold-pymunk" else "analytic"
    # the hold's own settings by the robot's scenario (the MJCF Panda's is the Panda's)
    hold: dict = {"backend": backend, "duration": 2.0 if quick else 10.0,
                  **HOLD_KWARGS.get(robot_key(make_robot(robot)), {})}
    return DynamicEnv(robot, task="hold", **hold, **common)


def metrics(scenario: str, trace: Trace, rest: bool = False) -> dict:
    """The leaderboard figures of one scenario's trace. Leakage statistics are over the steps
    (index 1 on): the reset state's info is computed before any action is known. A figure that
    is not finite (a run that stops singular ends on an inf leakage) is None, as result files
    hold it (strict JSON); ``<scenario>_singular`` or ``_diverged`` says why.

    Repeatability, three figures that tell lag from drift: ``repeatability_drift_K`` the
    distance |q - q(0)| at the end of the K cycles (lag and drift), ``repeatability_drift_last``
    the last cycle's |q(KT) - q((K-1)T)| (what one more cycle adds) and, for a run with a
    ``rest`` at A after the cycles, ``repeatability_drift_rest`` the distance at its end (a lag
    the rest lets settle is gone from it; null-space drift stays). The cycle's other figures
    are over the K cycles only."""
    return {k: None if isinstance(v, float) and not np.isfinite(v) else v
            for k, v in _figures(scenario, trace, rest).items()}


def _figures(scenario: str, trace: Trace, rest: bool = False) -> dict:
    stepped = trace.leakage[1:]
    if scenario == "ik":
        below = np.flatnonzero(trace.task_error < 1e-3)
        return {
            "final_error": float(trace.task_error[-1]),
            "time_to_1e-3": float(trace.t[below[0]]) if below.size else None,
            "leakage_mean": float(np.mean(stepped)),
            "leakage_max": float(np.max(stepped)),
        }
    if scenario == "cycle":
        done = trace.closures.size
        rested = rest and done > 0 and not trace.terminated  # the K cycles, then the rest
        end = int(trace.closure_steps[-1]) if rested else len(trace.t) - 1
        out = {
            "repeatability_drift_1": float(trace.closures[0]) if done else None,
            "repeatability_drift_K": float(np.linalg.norm(trace.q[end] - trace.q[0])),
            "repeatability_drift_last": float(trace.closures[-1]) if done else None,
            "cycles_completed": int(done),
            "cycle_tracking_max": float(np.max(trace.task_error[1:end + 1])),
            "cycle_leakage_mean": float(np.mean(stepped[:end])),  # along the closed path
        }
        if rested:
            out["repeatability_drift_rest"] = float(np.linalg.norm(trace.q[-1] - trace.q[0]))
        return out
    # the hold run's figure: the largest end-effector displacement from the held point [m]
    key = "hold_ee_displacement_pymunk" if scenario == "hold-pymunk" else "hold_ee_displacement"
    out = {key: float(np.max(trace.ee_displacement))}
    if trace.terminated:
        out[key + "_diverged_at"] = float(trace.t[-1])
    return out


def run_scenario(scenario: str, robot: str, method: Method, ritz_map, quick: bool,
                 cycles: int, seed: int, rest: float = 0.0):
    """One (scenario, robot, method) unit: (metrics, trace). Picklable for process pools."""
    env = make_env(scenario, robot, method.inverse, ritz_map, quick, cycles, rest,
                   **method.env_kwargs)
    trace = rollout(env, method.make_policy(env), seed)
    env.close()
    out = metrics(scenario, trace, rest > 0)
    out[f"{scenario}_engine"] = env.unwrapped.core.engine  # "numba" where the kernel ran
    if trace.singular:
        out[f"{scenario}_singular"] = trace.singular
    if trace.diverged:
        out[f"{scenario}_diverged"] = trace.diverged
    return out, trace
