"""Many (closed path, residual) rows as rows of one native vector env.

The held-out study runs every method on every test path; one :class:`~.path_env.PathCycleEnv`
per (method, path) steps one arm at a time from Python. Here each pair is a row of one
:class:`~ikgym.envs.KinematicVectorEnv`: row i starts at its path's q0 and follows its path's
reference (the reset option ``reference`` as a list, one per row), and the rows step together
in one compiled call.

A row's residual is its own Ritz map (the ``"ej"`` rows, e.g. the planner's c(z)): the env runs
``residual_mode="episode"`` around a base map c0 (``base``, else the first row's map), and row
i's action is a_i = (c_i - c0) / scale, with ``scale`` the power of two at or above the largest
|c_i - c0|, so c0 + scale a_i = c_i to rounding. Rows may instead carry a constant action (a
blend's alpha) or take a ``policy``'s actions step by step (a step-mode agent: it sees
:func:`observe`, the path env's observation).

:func:`run_rows` returns per row what :func:`~.heldout.score_unit` reports of its single env:
``leakage`` (mean over the steps), ``drift_K``, ``cycles`` (closures), ``closure_1``,
``singular`` (stopped singular or diverged), ``margin`` (:func:`extended_margin` along the
first cycle, ``"ej"`` rows) and ``leaves_box``; the leakage is the mean over the steps where
it is defined (:data:`NEVER_MOVED` for a row singular at its start). A row equals its single
env up to the rounding of c0 + scale a_i (the test compares them to 1e-12). Rows are grouped by
the kernel's reference kind (waypoints, ellipse, figure-eight), one env per group, ``chunk`` rows
at most; every method, the EJ/DC blends included, runs compiled. A configuration that runs
numpy (``kernel="numpy"``) runs one row per env: numpy's batched model terms round differently
with the batch size (M to 1e-15), which a run that does not close amplifies to order one, so a
row's figures would depend on the other rows.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ...envs import KinematicVectorEnv
from ...envs.config import MAX_NUM_ENVS
from ...envs.core import TASK_BOUND
from ...envs.scenarios_panda import fit_region
from ...fitting import AugmentingMap, Box
from ...robots import make_robot
from .closed import FEATURE_POINTS, ClosedPath
from .path_env import PERIOD

#: the leakage reported for a row whose own inverse is singular at its q0: it stops at its
#: first step without moving (a single env refuses such a start; the planner's SINGULAR)
NEVER_MOVED = 1e6
#: most rows one vector env holds at a time (longer batches run in chunks)
CHUNK = 1024


@dataclass(frozen=True)
class Row:
    """One row: a closed path, the Ritz map it runs (``"ej"``; None: the env's map) and the
    action it holds every step (None: zero, or the policy's)."""

    path: ClosedPath
    ritz_map: AugmentingMap | None = None
    action: np.ndarray | None = None


def fitting_box(robot) -> Box:
    """The robot's fitting region (the box the ``leaves_box`` column refers to)."""
    r = make_robot(robot)
    return fit_region(r) or Box.cube(r.n)


def extended_margin(robot, ritz: AugmentingMap, q) -> float:
    """min over q of sigma_min([J / sigma_max(J); Dh with unit rows]): how far the joint path
    stays from the extended singularity, unchanged by c -> c T (T invertible, s x s) when
    s = 1 and by any row scaling of Dh (J^E# is invariant under both)."""
    q = np.asarray(q, dtype=float)
    J = robot.jacobian(q)
    J = J / np.linalg.norm(J, 2, axis=(-2, -1))[..., None, None]
    Dh = ritz.Dh(q)
    Dh = Dh / np.linalg.norm(Dh, axis=-1, keepdims=True)
    return float(np.linalg.svd(np.concatenate([J, Dh], -2), compute_uv=False)[..., -1].min())


def reset_options(paths: Sequence[ClosedPath], cycles: int, period: float = PERIOD) -> dict:
    """The vector env's reset options that put row i on ``paths[i]``: its q0 and reference."""
    return {"q0": np.array([p.q0 for p in paths], dtype=float),
            "reference": [p.reference(cycles, period) for p in paths]}


def make_vector_env(robot, rows: int, cycles: int, period: float = PERIOD,
                    **kwargs) -> KinematicVectorEnv:
    """A vector env of ``rows`` path-cycle rows (the path env's task, legs and cycles); reset
    it with :func:`reset_options`."""
    kwargs.pop("task", None)
    return KinematicVectorEnv(rows, robot, kwargs.pop("inverse", "ej"), "cycle", cycles=cycles,
                              segment_time=period / 3, **kwargs)


def observe(env: KinematicVectorEnv, observation: np.ndarray,
            paths: Sequence[ClosedPath]) -> np.ndarray:
    """The rows' observations as :class:`~.path_env.PathObservation` makes them: (sin q, cos q,
    e, y_d') and each row's path features, clipped to the same bounds."""
    n, m = env.robot.n, env.robot.m
    keep = np.arange(2 * n + 2 * m)
    high = np.concatenate([env.core.obs_high[keep], np.full(FEATURE_POINTS * m, TASK_BOUND)])
    features = np.array([p.features() for p in paths])
    return np.clip(np.concatenate([observation[:, keep], features], axis=-1), -high, high)


def kind_groups(paths: Sequence[ClosedPath]) -> dict[str, list[int]]:
    """The indices of the paths of each reference kind of the kernel (waypoints for
    triangles, else the curve family): the rows of one vector env share a kind."""
    groups: dict[str, list[int]] = {}
    for i, path in enumerate(paths):
        groups.setdefault("waypoints" if path.family == "triangle" else path.family, []).append(i)
    return groups


def _scale(maps: Sequence[AugmentingMap], base: AugmentingMap) -> tuple[float, np.ndarray]:
    """The residual scale (a power of two) and the rows' actions a_i = (c_i - c0) / scale."""
    def spec(m: AugmentingMap):
        return getattr(m.basis, "spec", lambda: None)()

    for m in maps:
        if m.coefficients.shape != base.coefficients.shape or spec(m) != spec(base):
            raise ValueError("every row's map must have the base map's basis; run rows of "
                             "another basis in their own batch")
    delta = np.array([(m.coefficients - base.coefficients).ravel() for m in maps])
    largest = float(np.abs(delta).max(initial=0.0))
    scale = 1.0 if largest == 0.0 else float(2.0 ** np.ceil(np.log2(largest)))
    return scale, delta / scale


def run_rows(robot, rows: Sequence[Row], cycles: int, *, base: AugmentingMap | None = None,
             policy: Callable[[np.ndarray], np.ndarray] | None = None,
             period: float = PERIOD, chunk: int = CHUNK, trace: bool = False,
             **env_kwargs) -> list[dict]:
    """Run every row for ``cycles`` closed cycles of its path; per-row results in the order
    given (the module docstring). ``env_kwargs`` are the env's (``inverse``, ``ritz_map``,
    ``residual_mode``, ``residual_scale``, ``blend``, ``dt``, ...); rows with a map need
    ``inverse="ej"`` (the default) and no ``residual_mode``. ``policy`` maps the rows'
    observations (:func:`observe`) to their actions every step. ``trace=True`` adds each row's
    joint path ``q`` (steps + 1, n) and step leakages."""
    if not 1 <= chunk <= MAX_NUM_ENVS:
        raise ValueError(f"chunk must be in [1, {MAX_NUM_ENVS}], got {chunk!r}")
    r = make_robot(robot)
    out: list[dict | None] = [None] * len(rows)
    for index in kind_groups([row.path for row in rows]).values():
        for start in range(0, len(index), chunk):
            part = index[start:start + chunk]
            for i, result in zip(part, _run_group(r, [rows[i] for i in part], cycles, base,
                                                  policy, period, trace, dict(env_kwargs)),
                                 strict=True):
                out[i] = result
    return [o for o in out if o is not None]


def _run_group(robot, rows: list[Row], cycles: int, base, policy, period, trace,
               kwargs) -> list[dict]:
    given = dict(kwargs)
    maps = [row.ritz_map for row in rows]
    actions = None
    if any(m is not None for m in maps):
        if kwargs.get("inverse", "ej") != "ej" or "residual_mode" in kwargs:
            raise ValueError("rows with their own map run inverse='ej' in episode mode; give "
                             "no inverse other than 'ej' and no residual_mode")
        if any(m is None for m in maps):
            raise ValueError("give a map for every row of the batch or for none")
        base = base or maps[0]
        scale, actions = _scale(maps, base)  # type: ignore[arg-type]
        kwargs.update(inverse="ej", ritz_map=base, residual_mode="episode",
                      residual_scale=scale)
    paths = [row.path for row in rows]
    N = len(rows)
    env = make_vector_env(robot, N, cycles, period, **kwargs)
    if env.engine != "numba" and N > 1:  # numpy's batched arithmetic rounds with N: one a row
        env.close()
        return [u for row in rows for u in _run_group(robot, [row], cycles, base, policy,
                                                      period, trace, dict(given))]
    d = env.single_action_space.shape[0]
    own_maps = actions is not None
    if actions is None:
        actions = np.array([np.zeros(d) if row.action is None else
                            np.broadcast_to(np.asarray(row.action, float), (d,)) for row in rows])
    try:
        obs, info = env.reset(seed=0, options=reset_options(paths, cycles, period))
    except ValueError:  # the base map is singular at a row's q0: each row on its own map
        if not own_maps or N == 1:
            raise
        return [result for row in rows for result in _run_group(
            robot, [row], cycles, row.ritz_map, policy, period, trace, dict(given))]
    qs, leak = [info["q"].copy()], [info["leakage"].copy()]
    closures: list[list[float]] = [[] for _ in range(N)]
    ended = np.full(N, -1)  # the step at which a row ended (its last recorded step)
    stopped = np.zeros(N, dtype=bool)
    step = 0
    while (ended < 0).any():
        a = actions if policy is None else np.asarray(policy(observe(env, obs, paths)), float)
        obs, _, terminated, truncated, info = env.step(a)
        step += 1
        live = ended < 0
        qs.append(info["q"].copy())
        leak.append(info["leakage"].copy())
        mask = info.get("_closure_error")
        if mask is not None:
            for j in np.flatnonzero(mask & live):
                closures[j].append(float(info["closure_error"][j]))
        for key in ("singular", "diverged"):
            if key in info:
                stopped |= info["_" + key] & live
        done = (terminated | truncated) & live
        ended[done] = step
    env.close()
    Q, L = np.array(qs), np.array(leak)  # (steps + 1, N, n), (steps + 1, N)
    box = fitting_box(robot)
    first = int(round(period / env.dt))
    results = []
    for i, row in enumerate(rows):
        q = Q[:ended[i] + 1, i]
        margin = None
        if env.inverse.name == "ej" and policy is None:  # a step-mode agent has no one map
            margin = extended_margin(robot, row.ritz_map or env.inverse.map, q[:first + 1])
        stepped = L[1:ended[i] + 1, i]
        stepped = stepped[np.isfinite(stepped)]
        result: dict = {"leakage": float(np.mean(stepped)) if stepped.size else NEVER_MOVED,
                  "drift_K": float(np.linalg.norm(q[-1] - q[0])),
                  "cycles": len(closures[i]),
                  "closure_1": closures[i][0] if closures[i] else None,
                  "singular": bool(stopped[i]), "margin": margin,
                  "leaves_box": bool(np.any((q < np.asarray(box.lo)) | (q > np.asarray(box.hi))))}
        if trace:
            result.update(q=q, step_leakage=L[:ended[i] + 1, i])
        results.append(result)
    return results
