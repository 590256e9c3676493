"""Baselines on the held-out paths that need no training: the per-path planner and the Ritz
functional fitted over the training paths' distribution.

* :func:`plan`: on one path, the constant residual z of the well-posed chart
  (:class:`~.chart.ResidualChart`) with the lowest mean leakage of one closed cycle, found by
  feasible multi-start L-BFGS-B on a quasi-static surrogate and measured in the env, with the
  fixed budget :data:`PROBES`, :data:`STARTS`, :data:`LBFGSB` (version :data:`PLANNER`). It uses
  only the model and the path, so it is a deployable (model-based) per-path planner, not a
  hindsight oracle; its compute per path and the spread of its restarts are reported beside its
  score. A residual whose cycle does not close (< 1e-4 rad) is infeasible.
* :func:`fit_over_paths`: eq. (21) with the nodes of the quadrature replaced by the joint
  configurations the extended Jacobian visits along training paths (uniform weights, m(q)
  kept): the Ritz functional over the training distribution instead of the box. The joint paths
  depend on the map, so the fit is repeated from the new map's joint paths (``iterations``).
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve
from scipy.optimize import minimize
from scipy.stats import qmc

from ...envs import ZeroPolicy
from ...fitting import AugmentingMap, Box, integrands, make_basis, ritz_matrices
from ...inverses import leakage
from ...robots import make_robot
from ..scenarios import rollout
from . import continuation
from .batch import NEVER_MOVED, Row, run_rows
from .chart import ON_BOX, ResidualChart
from .closed import ClosedPath, follow
from .path_env import PERIOD, PathCycleEnv

#: objective of a constant residual whose run hits a singularity
SINGULAR = NEVER_MOVED


class ConstantPolicy:
    """The same action at every step (ZeroPolicy's ``predict`` signature)."""

    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self.action, state


#: a closure error above this (rad) means the joint path did not close: not repeatable
CLOSURE = 1e-4

#: the planner's definition (its budget and rules below, the surrogate's stride and Newton
#: steps). Whatever changes what :func:`plan` returns for a path changes this version, and with
#: it the held-out cache keys of the planner's units and labels
#: (:func:`~ikgym.benchmarks.rl.heldout.unit_key`), so no cached result of another definition
#: is served.
PLANNER = "ikgym.planner/2"
#: the fixed budget: Sobol probes (scrambled, seed 0) scored beside z = 0, and the L-BFGS-B
#: runs started from the best feasible ones
PROBES, STARTS = 64, 8
#: L-BFGS-B's options. ``ftol`` 0: a run stops on the projected gradient (``gtol``), a line
#: search that finds no decrease, or ``maxiter``, never on a relative reduction of the
#: objective, a stop whose point (and the env's leakage there) moves by up to 1e-6 relative
#: with the rounding of the iterates
LBFGSB = {"maxiter": 500, "ftol": 0.0, "gtol": 1e-8, "maxls": 20}
#: the central-difference step of the surrogate's gradient in z
EPS = 1e-5
#: the Sobol scrambling seed, the surrogate's stride (every 4th env step of the cycle) and its
#: Newton steps at each step target
SEED, STRIDE, NEWTON = 0, 4, 4
#: a start reaches the best when its leakage is within this relative distance of the best
AT_BEST = 1e-6


def budget() -> dict:
    """The planner's definition as data (:func:`plan`'s defaults): what the held-out results
    record and their cache keys hash."""
    return {"version": PLANNER, "probes": PROBES, "starts": STARTS, "sobol_seed": SEED,
            "stride": STRIDE, "newton": NEWTON, "eps": EPS, "lbfgsb": dict(LBFGSB),
            "at_best": AT_BEST,
            "choice": "the lowest one-cycle env leakage among z = 0 and the starts' optima"}


def cycle_leakage(env: PathCycleEnv, action) -> float:
    """Mean leakage delta along the env's cycle(s) under a constant residual; SINGULAR if the
    run hits a singularity or a cycle does not close (the joint path switched branches near an
    extended singularity, so the next cycle would differ)."""
    trace = rollout(env, ConstantPolicy(np.clip(action, -1, 1)))
    if trace.terminated or not np.all(trace.closures < CLOSURE):
        return SINGULAR
    return float(np.mean(trace.leakage[1:]))


def step_targets(path: ClosedPath, dt: float = 0.05, period: float = PERIOD,
                 stride: int = 1) -> np.ndarray:
    """y_d(t_k) (K, m) at the env's step times t_k = k dt of one cycle, every ``stride``-th
    one (and the period's end)."""
    ref = path.reference(1, period)
    steps = int(round(period / dt))
    times = np.arange(stride, steps + 1, stride) * dt
    if times[-1] < period - 1e-9:
        times = np.append(times, period)
    return np.array([ref(t)[0] for t in times])


def quasi_static_leakage(robot, ritz_map: AugmentingMap, path: ClosedPath, coefficients,
                         dt: float = 0.05, period: float = PERIOD, newton: int = 3,
                         stride: int = 1, engine: str = "numba") -> np.ndarray:
    """The env's mean leakage along one cycle for a batch of coefficients c (A, p, s) of
    ``ritz_map``'s basis, without
    integrating: the extended Jacobian's joint path is the level set {k(q) = y_d(t),
    h(q) = h(q0)} (up to the tracking error of the closed loop, ~1e-7 here), continued by
    Newton steps at the env's step times t_k = k dt (every ``stride``-th one: a coarser
    average, for speed). inf where the continuation fails, J-bar
    turns singular or the cycle does not close. The planner's fast surrogate; the planner's
    choice is then measured in the env.

    ``engine="numba"`` runs the compiled kernel (:func:`.continuation.quasi_static_leakage`),
    ``"numpy"`` the batched numpy loop below, the reference the tests hold the kernel to.
    """
    robot = make_robot(robot)
    targets = step_targets(path, dt, period, stride)
    if engine == "numba":
        return continuation.quasi_static_leakage(robot, ritz_map, path.q0, targets, newton,
                                                 CLOSURE)(coefficients)
    if engine != "numpy":
        raise ValueError(f"engine must be 'numba' or 'numpy', got {engine!r}")
    c = np.asarray(coefficients, dtype=float).reshape((-1, *ritz_map.coefficients.shape))
    A = len(c)
    q = np.tile(np.asarray(path.q0, dtype=float), (A, 1))

    def h_and_Dh(q):
        return (np.einsum("ap,aps->as", ritz_map.basis.values(q), c),
                np.einsum("aps,apn->asn", c, ritz_map.basis.jacobian(q)))

    h0 = h_and_Dh(q)[0]
    total, ok = np.zeros(A), np.ones(A, dtype=bool)
    for y_d in targets:
        for _ in range(newton):
            h, Dh = h_and_Dh(q)
            Jbar = np.concatenate([robot.jacobian(q), Dh], axis=-2)
            F = np.concatenate([robot.forward(q) - y_d, h - h0], axis=-1)
            bad = ~(np.abs(np.linalg.det(Jbar)) > continuation.SINGULAR_DET)
            ok &= ~bad
            Jbar[bad], F[bad] = np.eye(robot.n), 0.0
            q = q - np.linalg.solve(Jbar, F[..., None])[..., 0]
        h, Dh = h_and_Dh(q)
        J = robot.jacobian(q)
        Jbar = np.concatenate([J, Dh], axis=-2)
        residual = np.linalg.norm(np.concatenate([robot.forward(q) - y_d, h - h0], -1), axis=-1)
        ok &= ((residual < continuation.CONVERGED)
               & (np.abs(np.linalg.det(Jbar)) > continuation.SINGULAR_DET))
        Jbar[~ok] = np.eye(robot.n)
        J_inv = np.linalg.inv(Jbar)[..., : robot.m]
        total += np.where(ok, leakage(J, robot.inertia(q), J_inv), 0.0)
    ok &= np.linalg.norm(q - np.asarray(path.q0), axis=-1) < CLOSURE
    return np.where(ok, total / len(targets), np.inf)


def one_blas_thread():
    """A context in which BLAS runs on one thread (threadpoolctl, where installed): L-BFGS-B's
    level-1 BLAS calls on k-vectors cost 3-5x more with OpenBLAS's threads on a loaded machine
    (docs/heldout.md), and give the same iterates."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # not installed: the same result, slower
        return contextlib.nullcontext()
    return threadpool_limits(1, user_api="blas")


@dataclass(frozen=True)
class Restart:
    """One L-BFGS-B run of :func:`plan`: where it started and stopped, the surrogate there and
    the env's one-cycle leakage there (inf: infeasible or not closed; nan: not measured)."""

    start: np.ndarray
    z: np.ndarray
    surrogate: float
    env: float
    iterations: int

    def to_dict(self) -> dict:
        def number(x):
            return float(x) if np.isfinite(x) else None
        return {"start": self.start.tolist(), "z": self.z.tolist(),
                "surrogate": number(self.surrogate), "env": number(self.env),
                "iterations": self.iterations}


def spread(values) -> dict:
    """Best, median and worst of the restarts' finite leakages, how many reached the best
    (within :data:`AT_BEST` relative) and how many were infeasible; None for a figure that does
    not exist (no feasible restart)."""
    v = np.asarray(values, dtype=float)
    ok = v[np.isfinite(v)]
    if not ok.size:
        return {"starts": int(v.size), "best": None, "median": None, "worst": None,
                "at_best": 0, "infeasible": int(v.size)}
    best = float(ok.min())
    return {"starts": int(v.size), "best": best, "median": float(np.median(ok)),
            "worst": float(ok.max()),
            "at_best": int(np.sum(ok - best <= AT_BEST * abs(best))),
            "infeasible": int(v.size - ok.size)}


@dataclass(frozen=True)
class Plan:
    """What :func:`plan` chose for one path: z in the chart, the surrogate's and the env's
    leakage at z and at z = 0 (the Ritz map), the compute it took and every restart."""

    z: np.ndarray
    leakage: float  #: in the env, one cycle
    zero: float  #: the Ritz map in the env, one cycle
    surrogate: float
    seconds: float
    evaluations: int  #: surrogate evaluations (one per residual in a batch)
    restarts: tuple[Restart, ...] = ()

    @property
    def on_box(self) -> bool:
        return bool(np.max(np.abs(self.z), initial=0.0) >= ON_BOX)

    def spread(self) -> dict:
        """:func:`spread` of the restarts' env leakages (their surrogate values when the plan
        was not measured), with which of the two it is (``of``)."""
        measured = not np.isnan(self.leakage)
        return {"of": "env" if measured else "surrogate",
                **spread([r.env if measured else r.surrogate for r in self.restarts])}

    def record(self) -> dict:
        """The plan's fields of a held-out unit or label: compute, restarts and their spread."""
        return {"planner_seconds": self.seconds, "evaluations": self.evaluations,
                "on_box": self.on_box, "planner": PLANNER,
                "restarts": [r.to_dict() for r in self.restarts], "spread": self.spread()}


def surrogate(robot, residual_chart: ResidualChart, path: ClosedPath, dt: float,
              period: float = PERIOD, stride: int = 4, engine: str = "numba"):
    """z (A, k) -> the quasi-static mean leakage of one cycle (inf where infeasible), by the
    compiled kernel (``engine="numpy"``: the reference, :func:`quasi_static_leakage`)."""
    ritz, newton = residual_chart.ritz, NEWTON
    if engine == "numba":
        g = continuation.quasi_static_leakage(make_robot(robot), ritz, path.q0, step_targets(
            path, dt, period, stride), newton, CLOSURE)
        return lambda z: g(residual_chart.coefficients(np.atleast_2d(z)))

    def f(z):
        return quasi_static_leakage(robot, ritz, path, residual_chart.coefficients(
            np.atleast_2d(z)), dt, period, newton=newton, stride=stride, engine=engine)
    return f


def plan(robot, residual_chart: ResidualChart, path: ClosedPath, starts: int | None = None,
         probes: int | None = None, stride: int | None = None, dt: float = 0.05,
         seed: int | None = None, measure: bool = True, engine: str = "numba") -> Plan:
    """The per-path planner: the constant residual z in [-1, 1]^k of the lowest mean leakage
    on one closed cycle of ``path``, from the model and the path only (deployable), with a
    fixed budget (:func:`budget`; ``starts``, ``probes``, ``stride`` and ``seed`` default to
    it); deterministic given the path and the chart.

    Feasible multi-start: ``probes`` Sobol points and z = 0 are scored by the quasi-static
    surrogate (:func:`quasi_static_leakage`) in one batch, and L-BFGS-B (:data:`LBFGSB`) runs
    from each of the ``starts`` best feasible ones (ties kept in probe order). The gradient is
    a central difference (step :data:`EPS`) where both probes are feasible and a one-sided one
    where only one is (never zeroed); an infeasible iterate costs :data:`SINGULAR`, so the line
    search backs off. Every run's optimum and z = 0 are then measured in the env (one cycle
    each, the rows of one vector env; closure < :data:`CLOSURE`), and the plan is the lowest
    measured leakage, z = 0 when none is lower: never worse there than the Ritz map when z = 0
    closes. Without ``measure``, the lowest surrogate value among the runs. Every run is kept
    (:class:`Restart`), so the spread over restarts is part of the result (:meth:`Plan.spread`).
    ``engine`` is the surrogate's (:func:`surrogate`).
    """
    t0 = time.perf_counter()
    starts = STARTS if starts is None else starts
    probes = PROBES if probes is None else probes
    stride = STRIDE if stride is None else stride
    seed = SEED if seed is None else seed
    robot = make_robot(robot)
    k = residual_chart.k
    f = surrogate(robot, residual_chart, path, dt, stride=stride, engine=engine)
    calls = [0]

    def fun(z):
        batch = np.vstack([z, z + EPS * np.eye(k), z - EPS * np.eye(k)])
        L = f(batch)
        calls[0] += len(batch)
        if not np.isfinite(L[0]):
            return SINGULAR, np.zeros(k)
        up, down = L[1:k + 1], L[k + 1:]
        grad = np.where(np.isfinite(up) & np.isfinite(down), (up - down) / (2 * EPS),
                        np.where(np.isfinite(up), (up - L[0]) / EPS, (L[0] - down) / EPS))
        return L[0], np.where(np.isfinite(grad), grad, 0.0)

    x0s = np.vstack([np.zeros(k), 2 * qmc.Sobol(k, seed=seed).random(probes) - 1])
    L0 = f(x0s)
    calls[0] += len(x0s)
    feasible = np.flatnonzero(np.isfinite(L0))
    order = feasible[np.argsort(L0[feasible], kind="stable")][:starts]
    with one_blas_thread():
        runs = [minimize(fun, x0s[i], jac=True, method="L-BFGS-B", bounds=[(-1, 1)] * k,
                         options=LBFGSB) for i in order]
    found = [np.clip(r.x, -1, 1) for r in runs]
    values = [float(r.fun) if r.fun < SINGULAR else np.inf for r in runs]
    if measure:  # z = 0 and every optimum, the rows of one vector env
        zero, *env = env_leakages(robot, residual_chart, path, [np.zeros(k), *found], dt)
        env = [e if np.isfinite(v) else np.inf for e, v in zip(env, values, strict=True)]
    else:
        zero, env = np.nan, [np.nan] * len(runs)
    restarts = tuple(Restart(x0s[i], z, v, float(e), int(r.nit))
                     for i, z, v, e, r in zip(order, found, values, env, runs, strict=True))
    z, leak, sur = np.zeros(k), float(zero), float(L0[0])
    feasible_runs = [r for r in restarts if np.isfinite(r.surrogate)]
    if measure:
        for r in restarts:  # the first of equal leakages; z = 0 unless one is lower
            if np.isfinite(r.env) and (r.env < leak or not np.isfinite(leak)):
                z, leak, sur = r.z, r.env, r.surrogate
    elif feasible_runs:
        best = min(feasible_runs, key=lambda r: r.surrogate)  # the first of equal values
        z, sur = best.z, best.surrogate
    return Plan(np.asarray(z, dtype=float), float(leak), float(zero), float(sur),
                time.perf_counter() - t0, calls[0], restarts)


def env_leakages(robot, residual_chart: ResidualChart, path: ClosedPath, zs,
                 dt: float = 0.05) -> list[float]:
    """The env's mean leakage of one cycle of ``path`` under each c(z), as the rows of one
    vector env (:func:`~.batch.run_rows`); inf where the run stops or the cycle does not
    close (:func:`cycle_leakage`'s SINGULAR)."""
    rows = [Row(path, residual_chart.map(z)) for z in zs]
    return [np.inf if u["singular"] or u["closure_1"] is None or u["closure_1"] >= CLOSURE
            else u["leakage"]
            for u in run_rows(robot, rows, 1, base=residual_chart.ritz, dt=dt)]


def env_leakage(robot, residual_chart: ResidualChart, path: ClosedPath, z,
                dt: float = 0.05) -> float:
    """The env's mean leakage of one cycle of ``path`` under c(z); inf if it does not close
    (one single env: the reference :func:`env_leakages` equals)."""
    env = PathCycleEnv(robot, "ej", path=path, ritz_map=residual_chart.map(z), cycles=1,
                       dt=dt)
    L = cycle_leakage(env, np.zeros(env.action_space.shape))
    return np.inf if L >= SINGULAR else L


def fit_over_paths(robot, paths: list[ClosedPath], start: AugmentingMap, region: Box,
                   basis: str = "linear", degree: int = 2,
                   iterations: int = 2) -> tuple[AugmentingMap, dict]:
    """c minimising eq. (21) over the joint configurations of the training paths (see the
    module docstring); returns the map and what it was fitted on."""
    current, used = start, 0
    b = make_basis(basis, robot.n, degree)
    for _ in range(iterations):
        followed = follow(robot, current, paths, region)
        if not followed.ok.any():
            raise ValueError("the map follows none of the training paths; fit on other paths")
        nodes = followed.q[followed.ok, :-1].reshape(-1, robot.n)  # the last point is the first
        ing = integrands(robot, nodes)
        Q, R, D = ritz_matrices(b, ing, nodes, np.full(len(nodes), 1.0 / len(nodes)))
        c = cho_solve(cho_factor(Q), R)
        used = int(followed.ok.sum())
        current = AugmentingMap(b, c, {"robot": repr(robot), "fitted_on": "training paths",
                                       "paths": used, "nodes": len(nodes)})
    return current, {"paths": used, "nodes": int(len(nodes)), "iterations": iterations}


def zero_policy(env) -> ZeroPolicy:
    return ZeroPolicy(env.action_space, "zero")
