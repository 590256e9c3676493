"""Baselines on the held-out paths that need no training: the per-path oracle and the Ritz
functional fitted over the training paths' distribution.

* :func:`oracle_residual`: on one path, the best constant residual a in [-1, 1]^d (bounded
  Nelder-Mead on the mean leakage of one closed cycle, from a = 0, the Ritz map). A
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
from ..scenarios import rollout
from .path_env import PathCycleEnv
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


def oracle_residual(robot, ritz_map: AugmentingMap, path: ClosedPath, residual_scale: float,
                    maxfev: int = 100, **env_kwargs) -> tuple[np.ndarray, float, float]:
    """(a*, leakage at a*, leakage at a = 0) on one cycle of ``path``; never worse than a = 0."""
    env = PathCycleEnv(robot, "ej", path=path, ritz_map=ritz_map, cycles=1,
                       residual_scale=residual_scale, **env_kwargs)
    d = env.action_space.shape[0]
    zero = cycle_leakage(env, np.zeros(d))
    res = minimize(lambda a: cycle_leakage(env, a), np.zeros(d), method="Nelder-Mead",
                   bounds=[(-1, 1)] * d,
                   options={"maxfev": maxfev, "xatol": 1e-3, "fatol": 1e-6 * max(zero, 1e-12),
                            "initial_simplex": np.vstack([np.zeros(d), 0.5 * np.eye(d)])})
    if res.fun < zero:
        return np.clip(res.x, -1, 1), float(res.fun), zero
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
