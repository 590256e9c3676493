"""Baselines on the held-out paths that need no training: the per-path oracle and the Ritz
functional fitted over the training paths' distribution.

* :func:`oracle_residual`: on one path, the best constant residual a in [-1, 1]^d (L-BFGS-B on
  the mean leakage of one closed cycle, from a = 0, the Ritz map, and a few other starts). A
  path-conditioned episode-mode agent chooses one constant residual per path from the same box,
  so this is its ceiling. A residual whose cycle does not close (< 1e-4 rad) is infeasible.
* :func:`fit_over_paths`: eq. (21) with the nodes of the quadrature replaced by the joint
  configurations the extended Jacobian visits along training paths (uniform weights, m(q)
  kept): the Ritz functional over the training distribution instead of the box. The joint paths
  depend on the map, so the fit is repeated from the new map's joint paths (``iterations``).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import cho_factor, cho_solve
from scipy.optimize import minimize

from ...envs import ZeroPolicy
from ...fitting import AugmentingMap, Box, integrands, make_basis, ritz_matrices
from ...inverses import leakage
from ...robots import make_robot
from ..scenarios import rollout
from .path_env import PERIOD, PathCycleEnv
from .paths import ClosedPath, follow

#: objective of a constant residual whose run hits a singularity
SINGULAR = 1e6


class ConstantPolicy:
    """The same action at every step (ZeroPolicy's ``predict`` signature)."""

    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self.action, state


#: a closure error above this (rad) means the joint path did not close: not repeatable
CLOSURE = 1e-4


def cycle_leakage(env: PathCycleEnv, action) -> float:
    """Mean leakage delta along the env's cycle(s) under a constant residual; SINGULAR if the
    run hits a singularity or a cycle does not close (the joint path switched branches near an
    extended singularity, so the next cycle would differ)."""
    trace = rollout(env, ConstantPolicy(np.clip(action, -1, 1)))
    if trace.terminated or not np.all(trace.closures < CLOSURE):
        return SINGULAR
    return float(np.mean(trace.leakage[1:]))


def quasi_static_leakage(robot, ritz_map: AugmentingMap, path: ClosedPath, actions,
                         residual_scale: float, dt: float = 0.05, period: float = PERIOD,
                         newton: int = 3, stride: int = 1) -> np.ndarray:
    """The env's mean leakage along one cycle for a batch of constant residuals (A, d), without
    integrating: the extended Jacobian's joint path is the level set {k(q) = y_d(t),
    h(q) = h(q0)} (up to the tracking error of the closed loop, ~1e-7 here), continued by
    Newton steps at the env's step times t_k = k dt (every ``stride``-th one: a coarser
    average, for speed). inf where the continuation fails, J-bar
    turns singular or the cycle does not close. The oracle's fast surrogate; the oracle's
    choice is then measured in the env."""
    robot = make_robot(robot)
    actions = np.atleast_2d(actions)
    A, (p, s) = len(actions), ritz_map.coefficients.shape
    c = ritz_map.coefficients + residual_scale * actions.reshape(A, p, s)
    ref = path.reference(1, period)
    steps = int(round(period / dt))
    q = np.tile(np.asarray(path.q0, dtype=float), (A, 1))

    def h_and_Dh(q):
        return (np.einsum("ap,aps->as", ritz_map.basis.values(q), c),
                np.einsum("aps,apn->asn", c, ritz_map.basis.jacobian(q)))

    h0 = h_and_Dh(q)[0]
    total, ok = np.zeros(A), np.ones(A, dtype=bool)
    times = np.arange(stride, steps + 1, stride) * dt
    if times[-1] < period - 1e-9:
        times = np.append(times, period)
    for t in times:
        y_d = ref(t)[0]
        for _ in range(newton):
            h, Dh = h_and_Dh(q)
            Jbar = np.concatenate([robot.jacobian(q), Dh], axis=-2)
            F = np.concatenate([robot.forward(q) - y_d, h - h0], axis=-1)
            bad = ~(np.abs(np.linalg.det(Jbar)) > 1e-9)
            ok &= ~bad
            Jbar[bad], F[bad] = np.eye(robot.n), 0.0
            q = q - np.linalg.solve(Jbar, F[..., None])[..., 0]
        h, Dh = h_and_Dh(q)
        J = robot.jacobian(q)
        Jbar = np.concatenate([J, Dh], axis=-2)
        residual = np.linalg.norm(np.concatenate([robot.forward(q) - y_d, h - h0], -1), axis=-1)
        ok &= (residual < 1e-8) & (np.abs(np.linalg.det(Jbar)) > 1e-9)
        Jbar[~ok] = np.eye(robot.n)
        J_inv = np.linalg.inv(Jbar)[..., : robot.m]
        total += np.where(ok, leakage(J, robot.inertia(q), J_inv), 0.0)
    ok &= np.linalg.norm(q - np.asarray(path.q0), axis=-1) < CLOSURE
    return np.where(ok, total / len(times), np.inf)


def oracle_residual(robot, ritz_map: AugmentingMap, path: ClosedPath, residual_scale: float,
                    starts: int = 3, stride: int = 4,
                    **env_kwargs) -> tuple[np.ndarray, float, float]:
    """(a*, leakage at a*, leakage at a = 0) on one cycle of ``path``, both measured in the env;
    never worse than a = 0.

    L-BFGS-B in the box [-1, 1]^d on :func:`quasi_static_leakage`, its gradient by central
    differences evaluated in the same batch, from a = 0 and ``starts - 1`` random points, on
    every ``stride``-th step of the cycle.
    """
    env = PathCycleEnv(robot, "ej", path=path, ritz_map=ritz_map, cycles=1,
                       residual_scale=residual_scale, **env_kwargs)
    d = env.action_space.shape[0]
    eps = 1e-5

    def fun(a):
        batch = np.vstack([a, a + eps * np.eye(d), a - eps * np.eye(d)])
        L = quasi_static_leakage(env.robot, ritz_map, path, batch, residual_scale, env.dt,
                                 env.period, newton=4, stride=stride)
        if not np.all(np.isfinite(L)):
            return (L[0] if np.isfinite(L[0]) else SINGULAR), np.zeros(d)
        return L[0], (L[1:d + 1] - L[d + 1:]) / (2 * eps)

    rng = np.random.default_rng(0)
    x0s = [np.zeros(d), *rng.uniform(-0.8, 0.8, (starts - 1, d))]
    best = min((minimize(fun, x0, jac=True, method="L-BFGS-B", bounds=[(-1, 1)] * d)
                for x0 in x0s), key=lambda r: r.fun)
    zero = cycle_leakage(env, np.zeros(d))
    found = cycle_leakage(env, best.x)
    if found < zero:
        return np.clip(best.x, -1, 1), found, zero
    return np.zeros(d), zero, zero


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
