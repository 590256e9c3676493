"""A distribution of closed task paths in the fitted region, and a fixed held-out test set.

Three families, all sampled from joint-space configurations mapped by k(q), so that every path
starts at a configuration q0 with k(q0) on the path:

* ``triangle``: corners k(q_A), k(q_B), k(q_C), with q_A uniform in the region (shrunk by
  ``margin``) and q_B, q_C = q_A + uniform(-spread, spread)^n; followed A -> B -> C -> A with
  rest-to-rest legs (the bench's cycle, :class:`ikgym.envs.tasks.Reference`).
* ``ellipse``: y(theta) = y0 + U (cos theta - 1) + V sin theta, a smooth closed curve through
  y0 = k(q0), with U = J(q0) du, V = J(q0) dv for joint displacements du, dv uniform in
  (-spread / 2, spread / 2)^n; followed with a rest-to-rest time scaling theta = 2 pi s(t / T)
  per cycle;
* ``eight``: the figure-eight y0 + U sin theta + V sin theta cos theta, drawn like the ellipse;
  no method is fitted or trained on it (the shifted held-out set's new family).

A path is kept if it passes :meth:`PathSampler.check`. By default (``criteria="model"``) the
checks are the model's only (:func:`follow` without a map): a witness joint path of k(q) = y
continued by minimum-norm Newton steps must converge at every point (reachable), stay inside
the joint limits, keep J well conditioned and move continuously. With ``criteria="map"`` the
Ritz map's extended Jacobian must follow it (the earlier definition): the joint path
{q : k(q) = y(sigma), h(q) = h(q0)} must converge, stay inside the region, keep J well
conditioned (sigma_min / sigma_max of J >= ``rcond``), keep clear of the extended singularity
(sigma_min of [J; Dh] >= ``ext_rcond``), move continuously and close. A user-given path that
fails raises a ValueError that names the check.

The agent observes a path by :meth:`ClosedPath.features`: ``FEATURE_POINTS`` points equally
spaced in the path parameter (a triangle's corners and edge midpoints), the same size for both
families.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from ...envs.tasks import Reference, smoothstep
from ...fitting import AugmentingMap, Box, fit
from ...fitting.files import parse_json, read_bounded, write_atomic
from ...robots import ROBOTS, Manipulator, make_robot
from ...robots.validation import json_numbers, printable

FAMILIES = ("triangle", "ellipse", "eight")
#: the training distribution's families; ``eight`` is the shifted test set's new family
TRAIN_FAMILIES = ("triangle", "ellipse")
FEATURE_POINTS = 6
SCHEMA = "ikgym.paths/1"
#: the held-out test sets' seed (the shifted set's is TEST_SEED + 1; training envs draw from
#: their own reset seeds)
TEST_SEED = 20_261_213
#: the validation paths' seed and count (the training distribution, never a test set): what a
#: tuned choice is measured on (tests/test_validation_split.py keeps development off the test
#: seed)
VALIDATION_SEED, VALIDATION_PATHS = 7, 16


@dataclass(frozen=True)
class ClosedPath:
    """One closed task path: its family, its start configuration q0 and its parameters.

    ``points`` holds the corners (3, m) of a triangle, or (y0, U, V) (3, m) of an ellipse.
    """

    family: str
    q0: tuple[float, ...]
    points: tuple[tuple[float, ...], ...]

    @property
    def array(self) -> np.ndarray:
        return np.asarray(self.points, dtype=float)

    def point(self, sigma) -> np.ndarray:
        """y(sigma) for sigma in [0, 1] along one loop (batched), shape (..., m)."""
        sigma = np.asarray(sigma, dtype=float)[..., None]
        P = self.array
        if self.family != "triangle":
            return curve(self.family, P, 2 * np.pi * sigma)[0]
        loop = np.concatenate([P, P[:1]])
        x = np.clip(sigma * 3, 0, 3)
        i = np.minimum(x.astype(int), 2)
        tau = x - i
        return loop[i[..., 0]] + (loop[i[..., 0] + 1] - loop[i[..., 0]]) * tau

    def features(self) -> np.ndarray:
        """What the agent observes of the path: FEATURE_POINTS points y(i / FEATURE_POINTS)."""
        return self.point(np.arange(FEATURE_POINTS) / FEATURE_POINTS).ravel()

    def reference(self, cycles: int, period: float):
        """y_d(t) for ``cycles`` loops of ``period`` seconds each (rest to rest per leg)."""
        if self.family == "triangle":
            return Reference.cycle(self.array, cycles, period / 3)
        return CurveReference(self.array, period, period * cycles, self.family)

    def to_dict(self) -> dict:
        return {"family": self.family, "q0": list(self.q0), "points": [list(p) for p in
                                                                         self.points]}

    @classmethod
    def from_dict(cls, data: dict) -> ClosedPath:
        return cls(str(data["family"]), tuple(float(x) for x in data["q0"]),
                   tuple(tuple(float(x) for x in p) for p in data["points"]))


def curve(family: str, P: np.ndarray, theta) -> tuple[np.ndarray, np.ndarray]:
    """y(theta) and dy/dtheta of a smooth closed curve through y0 at theta = 0 (P = y0, U, V):
    the ellipse y0 + U (cos theta - 1) + V sin theta, or the figure-eight
    y0 + U sin theta + V sin theta cos theta (two lobes, crossing at y0)."""
    y0, U, V = P
    c, s = np.cos(theta), np.sin(theta)
    if family == "ellipse":
        return y0 + U * (c - 1) + V * s, -U * s + V * c
    return y0 + U * s + V * s * c, U * c + V * (c * c - s * s)


@dataclass(frozen=True)
class CurveReference:
    """y_d(t) on a smooth closed curve (:func:`curve`), theta = 2 pi s(tau) per cycle (s the
    smoothstep), and its rate.

    ``segment_time`` is a third of the period: the environment counts a closed cycle every
    three legs (the triangle's), so a cycle ends exactly when theta returns to 0.
    """

    points: np.ndarray  #: y0, U, V
    period: float
    duration: float
    family: str = "ellipse"

    @property
    def segment_time(self) -> float:
        return self.period / 3

    @property
    def waypoints(self) -> np.ndarray:
        return self.points[:1]

    def compiled_form(self):
        """(family, points, period, cycles): what the envs' compiled kernel evaluates."""
        return self.family, self.points, self.period, max(int(round(self.duration / self.period)),
                                                        0)

    def __call__(self, t: float):
        k = min(int(t // self.period), max(int(round(self.duration / self.period)) - 1, 0))
        tau = min(max(t / self.period - k, 0.0), 1.0)
        s, ds = smoothstep(tau)
        theta, rate = 2 * np.pi * s, 2 * np.pi * ds / self.period
        y, dy = curve(self.family, self.points, theta)
        return y, dy * rate


# -- following a path with the extended Jacobian ------------------------------------------------
@dataclass(frozen=True)
class Followed:
    """What :func:`follow` found for a batch of paths."""

    ok: np.ndarray  #: (B,) the path passed every check
    reason: list  #: per path: None, or the first check it failed
    q: np.ndarray  #: (B, S + 1, n) the joint path at sigma = 0, 1/S, ..., 1


#: the checks of :func:`follow` at each point, in the order they are asked (the first one a path
#: fails is its reason); the Newton steps' extended singularity comes first
UNREACHABLE = "it is unreachable (no solution of k(q) = y nearby)"
UNFOLLOWABLE = ("the extended Jacobian cannot follow it (no solution of k(q) = y, h(q) = h(q0) "
                "nearby)")
STEP_SINGULAR = "it passes through an extended singularity of [J; Dh] of the Ritz map"
JUMPS = "the joint path jumps (a branch switch near a singularity)"
LEAVES = "the joint path leaves the region"
NEAR_SINGULAR = "it passes near a singularity of J"
NEAR_EXTENDED = "it passes near an extended singularity of [J; Dh] of the Ritz map"
#: most a Newton step of :func:`follow` moves one joint (rad)
STEP_CLIP = 0.3


def follow(robot: Manipulator, ritz_map: AugmentingMap | None, paths: list[ClosedPath],
           region: Box | None, samples: int = 48, rcond: float = 0.05, ext_rcond: float = 0.05,
           max_step: float = 0.5, newton: int = 6, engine: str = "numba") -> Followed:
    """Continue a joint path along each path (batched Newton steps) and check it.

    With a ``ritz_map``: the extended Jacobian's joint path, k(q) = y(sigma), h(q) = h(q0),
    checked as the module docstring says (the map's own followability). With ``ritz_map=None``:
    the model-level check of the test sets, with no method's map in it: a witness joint path
    by minimum-norm Newton steps on k(q) = y(sigma) alone, which must converge at every point
    (reachable), stay inside ``region`` (the joint limits; None: none), keep J well conditioned
    and move continuously; no closure is asked of it (only an extended Jacobian closes).

    ``engine="numba"`` continues the joint paths in the compiled kernel
    (:func:`.continuation.follow_kernel`), ``"numpy"`` in the batched numpy loop, the reference
    the tests hold the kernel to; the checks are the same code.
    """
    if engine not in ("numba", "numpy"):
        raise ValueError(f"engine must be 'numba' or 'numpy', got {engine!r}")
    B = len(paths)
    q0 = np.array([p.q0 for p in paths], dtype=float)
    sig = np.arange(samples + 1) / samples
    targets = np.stack([p.point(sig) for p in paths], axis=1)  # (S+1, B, m)
    if engine == "numba":
        from .continuation import follow as compiled

        out, singular, redo = compiled(robot, ritz_map, q0, targets.transpose(1, 0, 2),
                                       newton, STEP_CLIP)
        if redo.any():  # where the kernel's pseudo-inverse declines, numpy's SVD decides
            out[redo], singular[redo] = _continue(robot, ritz_map, q0[redo], targets[:, redo],
                                                  newton)
    else:
        out, singular = _continue(robot, ritz_map, q0, targets, newton)
    failed = _checks(robot, ritz_map, q0, targets, out, singular, region, rcond, ext_rcond,
                     max_step)
    reason: list = [None] * B
    start_error = np.linalg.norm(robot.forward(q0) - targets[0], axis=-1)
    checks = [STEP_SINGULAR, UNREACHABLE if ritz_map is None else UNFOLLOWABLE, JUMPS, LEAVES,
              NEAR_SINGULAR, NEAR_EXTENDED]
    for i in range(B):
        if start_error[i] > 1e-6:
            reason[i] = "k(q0) is not the path's start point"
        elif failed[i].any():
            reason[i] = checks[int(np.argmax(failed[i].ravel())) % len(checks)]
        elif ritz_map is not None and np.linalg.norm(out[i, -1] - out[i, 0]) > 1e-6:
            reason[i] = "the joint path does not close"
    ok = np.array([r is None for r in reason])
    return Followed(ok, reason, out)


def _continue(robot: Manipulator, ritz_map: AugmentingMap | None, q0: np.ndarray,
              targets: np.ndarray, newton: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`follow`'s Newton continuation in numpy: the joint paths (B, S + 1, n) through
    the targets (S + 1, B, m), and where a step met an extended singularity (B, S + 1)."""
    n = robot.n
    q = q0.copy()
    h0 = None if ritz_map is None else ritz_map.h(q)
    out = np.empty((len(q), len(targets), n))
    singular = np.zeros((len(q), len(targets)), dtype=bool)

    def newton_step(q, y_d, k):
        y, J = robot.forward(q), robot.jacobian(q)
        if ritz_map is None:
            return np.einsum("bnm,bm->bn", np.linalg.pinv(J), y - y_d)
        assert h0 is not None
        F = np.concatenate([y - y_d, ritz_map.h(q) - h0], axis=-1)
        Jbar = np.concatenate([J, ritz_map.Dh(q)], axis=-2)
        bad = ~(np.abs(np.linalg.det(Jbar)) > 1e-12)  # also NaN
        singular[bad, k] = True
        Jbar[bad], F[bad] = np.eye(n), 0.0
        return np.linalg.solve(Jbar, F[..., None])[..., 0]

    for k in range(len(targets)):
        for _ in range(newton):
            q = q - np.clip(newton_step(q, targets[k], k), -STEP_CLIP, STEP_CLIP)
        out[:, k] = q
    return out, singular


def _checks(robot: Manipulator, ritz_map: AugmentingMap | None, q0, targets, out, singular,
            region: Box | None, rcond: float, ext_rcond: float, max_step: float) -> np.ndarray:
    """(B, S + 1, 6): which of :func:`follow`'s checks each point of the joint paths fails,
    in the order of its reasons (step singular, not converged, jump, region, J, [J; Dh])."""
    y, J = robot.forward(out), robot.jacobian(out)
    F = y - targets.transpose(1, 0, 2)
    if ritz_map is not None:
        F = np.concatenate([F, ritz_map.h(out) - ritz_map.h(q0)[:, None]], -1)
    prev = np.concatenate([q0[:, None], out[:, :-1]], axis=1)
    sv = np.linalg.svd(J, compute_uv=False)
    failed = np.zeros(out.shape[:2] + (6,), dtype=bool)
    failed[..., 0] = singular
    failed[..., 1] = ~(np.linalg.norm(F, axis=-1) < 1e-8)
    failed[..., 2] = np.linalg.norm(out - prev, axis=-1) > max_step
    if region is not None:
        failed[..., 3] = np.any((out < np.asarray(region.lo)) | (out > np.asarray(region.hi)), -1)
    failed[..., 4] = sv[..., -1] < rcond * sv[..., 0]
    if ritz_map is not None:
        Jbar = np.concatenate([J, ritz_map.Dh(out)], axis=-2)
        failed[..., 5] = np.linalg.svd(Jbar, compute_uv=False)[..., -1] < ext_rcond
    return failed


# -- the distribution ---------------------------------------------------------------------------
@dataclass
class PathSampler:
    """Closed paths of ``families``, drawn from ``rng`` and kept if they pass the checks.

    ``criteria="model"`` (default): model-level checks only (:func:`follow` with no map:
    reachable, inside ``limits``, clear of singularities of J), so the distribution favours no
    method. ``criteria="map"``: the paths ``ritz_map`` itself follows (the earlier definition,
    kept for comparison); ``ritz_map`` defaults there to the linear Ritz fit over ``region``,
    the map the environments' ``inverse="ej"`` starts from. ``region`` defaults to the fitting
    box (the paper's (0, pi/2)^n; the Panda's box around its ready pose). Start
    configurations are drawn in ``region`` shrunk by ``margin``; ``limits`` defaults to the
    robot's joint limits (None for the paper's arms, which state none).
    """

    robot: Manipulator
    ritz_map: AugmentingMap | None = None
    region: Box | None = None
    margin: float = 0.1
    spread: float = 0.6
    families: tuple[str, ...] = TRAIN_FAMILIES
    criteria: str = "model"
    limits: Box | None = None

    def __post_init__(self):
        from ...envs.scenarios_panda import fit_region

        self.robot = make_robot(self.robot)
        self.region = self.region or fit_region(self.robot) or Box.cube(self.robot.n)
        if self.ritz_map is None and self.criteria == "map":
            self.ritz_map = reference_map(self.robot, self.region)
        unknown = [f for f in self.families if f not in FAMILIES]
        if unknown or not self.families:
            raise ValueError(f"unknown path families {unknown}; choose from {', '.join(FAMILIES)}")
        if self.criteria not in ("model", "map"):
            raise ValueError(f"criteria must be 'model' or 'map', got {self.criteria!r}")
        if self.limits is None and self.robot.joint_limits is not None:
            lo, hi = self.robot.joint_limits
            self.limits = Box(tuple(map(float, lo)), tuple(map(float, hi)))
        self._queue: list[ClosedPath] = []
        self._turn = 0

    def check(self, paths: list[ClosedPath]) -> Followed:
        """:func:`follow` under this sampler's criteria."""
        if self.criteria == "model":
            return follow(self.robot, None, paths, self.limits)
        return follow(self.robot, self.ritz_map, paths, self.region)

    def clear(self) -> None:
        """Forget the paths drawn but not yet handed out (after reseeding)."""
        self._queue.clear()
        self._turn = 0

    def candidates(self, rng: np.random.Generator, count: int,
                   family: str | None = None) -> list[ClosedPath]:
        """``count`` unchecked paths of ``family`` (default: each of a random family)."""
        n = self.robot.n
        assert self.region is not None  # __post_init__ set it
        lo = np.asarray(self.region.lo) + self.margin
        hi = np.asarray(self.region.hi) - self.margin
        out = []
        pick = family
        for _ in range(count):
            family = pick or self.families[rng.integers(len(self.families))]
            q0 = rng.uniform(lo, hi)
            if family == "triangle":
                qs = np.clip(q0 + rng.uniform(-self.spread, self.spread, (2, n)), lo, hi)
                pts = self.robot.forward(np.vstack([q0, qs]))
            else:
                d = rng.uniform(-self.spread, self.spread, (2, n)) / 2
                J = self.robot.jacobian(q0)
                pts = np.vstack([self.robot.forward(q0), J @ d[0], J @ d[1]])
            out.append(ClosedPath(family, tuple(q0.tolist()), tuple(map(tuple, pts.tolist()))))
        return [p for p in out if not degenerate(p)]

    def sample(self, rng: np.random.Generator, count: int = 1, batch: int = 16,
               max_batches: int = 1000) -> list[ClosedPath]:
        """``count`` paths that pass every check, the families taken in turn (so both are
        equally frequent, although ellipses pass the checks less often), deterministic in
        ``rng``."""
        found: list[ClosedPath] = []
        for _ in range(max_batches):
            while len(found) < count:
                family = self.families[self._turn % len(self.families)]
                queue = [p for p in self._queue if p.family == family]
                if not queue:
                    break
                self._queue.remove(queue[0])
                found.append(queue[0])
                self._turn += 1
            if len(found) == count:
                return found
            cands = self.candidates(rng, batch, family)
            if cands:
                res = self.check(cands)
                self._queue += [p for p, ok in zip(cands, res.ok, strict=True) if ok]
        raise ValueError(f"could not sample {count} followable paths for {self.robot!r} in "
                         f"{max_batches} batches; widen the region or lower spread")


_MAPS: dict = {}


def reference_map(robot: Manipulator, region: Box) -> AugmentingMap:
    """The linear Ritz fit over ``region`` that defines which paths are followable (cached)."""
    key = (repr(robot), region)
    if key not in _MAPS:
        _MAPS[key] = fit(robot, "linear", region, tol=1e-4).map
    return _MAPS[key]


def degenerate(path: ClosedPath, tol: float = 1e-3) -> str | None:
    """Why ``path`` is degenerate (no area: repeated or collinear corners, flat ellipse), or
    None. ``tol`` is in task units (m) squared for the area."""
    P = path.array
    a, b = (P[1] - P[0], P[2] - P[0]) if path.family == "triangle" else (P[1], P[2])
    area = np.sqrt(max(float(a @ a * (b @ b) - (a @ b) ** 2), 0.0))
    if area < tol:
        what = ("corners are repeated or collinear" if path.family == "triangle"
                else "axes U and V are parallel or zero")
        return f"its {what} (area {area:.1e} < {tol:.0e})"
    return None


def real_array(value, shape: tuple[int, ...], what: str) -> np.ndarray:
    """``value`` (lists or an array) as a float array of ``shape``, of real numbers only (a
    string "0.1" is not converted) and finite; ValueError ``what`` otherwise."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):  # ragged lists
        arr = np.empty(0)
    if arr.dtype.kind not in "iuf" or arr.shape != shape or not np.isfinite(arr).all():
        raise ValueError(f"{what}, got {printable(value, 80)}")
    return arr.astype(float)


def parse_path(robot: Manipulator, sampler: PathSampler, given) -> ClosedPath:
    """A user-given path (a ClosedPath, or a dict: ``family``, ``points`` and optionally
    ``q0``), checked: degenerate, unreachable or unfollowable paths raise ValueError.

    Without ``q0`` the start configuration is solved for: the robot is redundant, so many q in
    the region have k(q) = the start point, and each gives another joint path (the level set
    h(q) = h(q0)); the first one that passes ``sampler``'s checks
    (:meth:`PathSampler.check`) is taken.
    """
    region = sampler.region
    assert region is not None  # __post_init__ set it
    if isinstance(given, ClosedPath):
        starts = [given]
    else:
        if not isinstance(given, dict) or given.get("family") not in FAMILIES:
            raise ValueError(f"options['path'] must be a ClosedPath or a dict with family "
                             f"({' or '.join(FAMILIES)}) and points, got {printable(given, 80)}")
        pts = real_array(given.get("points"), (3, robot.m),
                         f"path points must be 3 finite points of {robot.m} task coordinates")
        q0s = ([real_array(given["q0"], (robot.n,), f"path q0 must be {robot.n} finite joint "
                           f"angles")] if given.get("q0") is not None
               else start_configurations(robot, pts[0], region))
        starts = [ClosedPath(given["family"], tuple(q.tolist()), tuple(map(tuple, pts.tolist())))
                  for q in q0s]
    path = starts[0]
    if len(path.q0) != robot.n or np.shape(path.points) != (3, robot.m):
        raise ValueError(f"path is for n = {len(path.q0)} joints and m = "
                         f"{np.shape(path.points)[-1]} task coordinates; {robot!r} has n = "
                         f"{robot.n}, m = {robot.m}")
    why = degenerate(path)
    if why:
        raise ValueError(f"degenerate path: {why}; give a path that encloses an area")
    samples = path.point(np.linspace(0, 1, 13))
    if not all(robot.reaches(y) for y in samples):
        raise ValueError(f"unreachable path: part of it is outside the workspace of {robot!r}")
    res = sampler.check(starts)
    if not res.ok.any():
        raise ValueError(f"path not followable: {res.reason[0]}; give a smaller path inside "
                         f"k(region)")
    return starts[int(np.argmax(res.ok))]


def start_configurations(robot: Manipulator, y, region: Box, starts: int = 16) -> list:
    """Configurations q in ``region`` with k(q) = y (bounded least squares from several
    starts, distinct ones kept), or ValueError if there is none."""
    lo, hi = np.asarray(region.lo), np.asarray(region.hi)
    rng = np.random.default_rng(0)
    found: list[np.ndarray] = []
    for x0 in [(lo + hi) / 2, *rng.uniform(lo, hi, (starts - 1, robot.n))]:
        r = least_squares(lambda q: robot.forward(q) - y, x0, jac=robot.jacobian,
                          bounds=(lo, hi))
        if r.cost < 1e-14 and all(np.linalg.norm(r.x - q) > 1e-3 for q in found):
            found.append(r.x)
    if not found:
        raise ValueError(f"unreachable path: its start {np.asarray(y).tolist()} is k(q) for no "
                         f"q in the fitted region {region.to_dict()}")
    return found


# -- the held-out test set, as a file beside the leaderboard ------------------------------------
def robot_name(robot) -> str:
    if isinstance(robot, str):
        return robot
    for name, make in ROBOTS.items():
        if repr(make()) == repr(robot):
            return name
    raise ValueError(f"{robot!r} is not a named robot ({', '.join(ROBOTS)})")


def test_set(robot: str, count: int = 64, seed: int = TEST_SEED) -> list[ClosedPath]:
    """The fixed held-out test paths of ``robot`` (deterministic in ``seed``)."""
    return PathSampler(make_robot(robot)).sample(np.random.default_rng(seed), count)


def save_paths(path, robot: str, paths: list[ClosedPath], seed: int | None = None) -> Path:
    data = {"schema": SCHEMA, "robot": robot, "seed": seed,
            "paths": [p.to_dict() for p in paths]}
    return write_atomic(path, json.dumps(data, indent=1) + "\n")


#: a test-set file is read back only up to this size (4096 paths are ~2 MB)
MAX_PATHS_BYTES = 1 << 24


def load_paths(path, robot: str, max_paths: int = 4096) -> list[ClosedPath]:
    """The paths in a test-set file, checked as the data it is (size-bounded, strict JSON read
    without blocking on a FIFO, each path's family and its numbers: JSON numbers, finite, of
    the robot's shapes) and as paths: each must pass the checks it was drawn under
    (:meth:`PathSampler.check`: k(q0) its start, reachable, inside the joint limits, clear of
    singularities of J) and enclose an area. ValueError naming the path and the field or check
    if it is not one, of another robot, or holds more than ``max_paths``."""
    r = make_robot(robot)
    what = f"test set {printable(path)}"
    data = parse_json(read_bounded(Path(path), MAX_PATHS_BYTES, what), what)
    if not isinstance(data, dict) or data.get("schema") != SCHEMA:
        raise ValueError(f"{printable(path)} is not a test set of schema {SCHEMA!r}")
    if data.get("robot") != robot:
        raise ValueError(f"{what} is for robot {printable(data.get('robot'), 40)}, not "
                         f"{robot!r}; pass the test set of {robot!r}")
    seed = data.get("seed")
    if seed is not None and not (isinstance(seed, int) and not isinstance(seed, bool)
                                 and 0 <= seed < 2**32):
        raise ValueError(f"{what}: seed must be null or an integer in [0, 2^32), got "
                         f"{printable(seed, 40)}")
    paths = data.get("paths")
    if not isinstance(paths, list) or not paths:
        raise ValueError(f"{what}: paths must be a non-empty list")
    if len(paths) > max_paths:
        raise ValueError(f"{what} holds {len(paths)} paths, more than the {max_paths} allowed; "
                         f"pass a smaller test set")
    numbers = "finite JSON numbers (not strings or booleans)"
    out = []
    for i, p in enumerate(paths):
        where = f"{what}, path {i}"
        if not isinstance(p, dict) or not isinstance(p.get("family"), str) \
                or p["family"] not in FAMILIES:
            raise ValueError(f"{where}: family must be one of {', '.join(FAMILIES)}")
        if set(p) != {"family", "q0", "points"}:
            raise ValueError(f"{where} must have exactly the fields family, q0 and points")
        if not json_numbers(p["q0"], (r.n,)):
            raise ValueError(f"{where}: q0 must be a list of {r.n} {numbers}, got "
                             f"{printable(p['q0'], 80)}")
        if not json_numbers(p["points"], (3, r.m)):
            raise ValueError(f"{where}: points must be 3 lists of {r.m} {numbers}, got "
                             f"{printable(p['points'], 80)}")
        out.append(ClosedPath.from_dict(p))
    found = PathSampler(r).check(out)  # a file is not trusted to hold what the sampler drew
    for i, (path_, reason) in enumerate(zip(out, found.reason, strict=True)):
        reason = reason or degenerate(path_)
        if reason:
            raise ValueError(f"{what}, path {i}: not a test path: {reason}")
    return out
