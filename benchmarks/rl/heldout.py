"""The held-out benchmark: every method on closed paths it has not seen, under one protocol.

Two saved test sets per robot (``heldout_paths_<robot>[_shifted].json`` beside the results),
both filtered by model-level criteria only (:meth:`~.paths.PathSampler.check`: reachable,
inside the joint limits, clear of singularities of J; no method's map decides):

``model``
    the training distribution's families and spread (:data:`TEST_SETS`);
``shifted``
    a wider spread and a family no method was fitted or trained on (the figure-eight).

Each path is followed for ``cycles`` closed cycles in :class:`~.path_env.PathCycleEnv`.

One protocol for every method. Each method is reported as it runs (``<method>``) and under
the guard (``<method>+guard``), the same switch for all: before a path is run, a rehearsal of
one cycle in the model must close (|q(T) - q(0)| < :data:`~.planner.CLOSURE`) without a
singular stop, and an extended-Jacobian method must keep its scale-invariant extended margin
(:func:`extended_margin` >= the robot's :data:`GUARD_MARGIN`) along it. A path that fails
runs the first of a fixed chain of untrained methods (:data:`FALLBACKS`) whose own rehearsal
passes; a path where none passes is a failure. The env is deterministic, so the rehearsal is
the run's first cycle. Leaving the fitting box is not a reason to refuse a residual: it is the
column ``leaves_box``.

Methods: every leaderboard baseline (:data:`~..methods.BASELINES`), the Ritz functional fitted
over training paths (``ej-ritz-paths``, ``ej-ritz-paths-poly2``), the per-path ``planner``
(:func:`~.planner.plan` with its fixed budget, :func:`~.planner.budget`; its compute per path and
the spread of its restarts reported), the ``amortized-*`` models
(:mod:`~.amortized`, trained on planner labels of :data:`LABEL_PATHS` training paths), constant
EJ/DC blends (``blend-<alpha>``) and every path agent found (:mod:`~.generalize`).

Scores per row (:func:`summarise`), the primary endpoints first: the ``failure_rate`` (paths
not closed to 1e-3 rad after K cycles, or stopped) with its 95 % hierarchical-bootstrap
interval over paths and seeds (:mod:`~..protocol.statistics`) and the median leakage over the
paths (a stopped run at +inf) with its interval, and the paired tests of both against
``ej-ritz``, the planner and the best amortised model (:data:`BEST_AMORTIZED`, chosen on
validation paths): McNemar on the failures, the sign test, Wilcoxon and a bootstrap interval
of the median difference on the leakage. Secondary: the mean leakage over the runs that
closed (``leakage_closed``), the median drift and ``gain_median``, the per-path median of
(L_ritz - L) / (L_ritz - L_planner). No figure averages a failing run's leakage.

Results go to ``heldout.json`` (per-path results, each with the residual z it ran, and the key
it is cached under: :func:`unit_key`, everything the result depends on, the planner's version
and budget included for its units and labels) and ``heldout.md``. The
file is read back as untrusted input (:func:`check_unit`); the run holds the folder's lock.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ...fitting import AugmentingMap
from ...fitting.files import folder_lock, output_folder, write_atomic
from ...robots import make_robot, positive_int
from ...robots.validation import json_number, printable
from ..executors import make_executor
from ..leaderboard import fmt, pareto_fronts
from ..methods import BASELINES
from ..paths.amortized import amortize
from ..paths.batch import Row, extended_margin, fitting_box, run_rows
from ..paths.chart import RESIDUAL_BOX, ResidualChart
from ..paths.closed import (
    FAMILIES,
    ClosedPath,
    PathSampler,
    load_paths,
    save_paths,
)
from ..paths.planner import CLOSURE, ConstantPolicy, budget, fit_over_paths, plan
from ..pool import check_workers, raise_received, run_units
from ..protocol import endpoints, statistics
from ..protocol.suites import HELDOUT_SETS
from ..scenarios import rollout
from .agents import read_bounded
from .blend import blend_kwargs
from .generalize import FIT_TOL, PathAgent, load_policy, scan

CYCLES = endpoints.CYCLES
TEST_PATHS = 64
#: most test paths and cycles one run may ask for (a 3R path-cycle is ~0.1 s per method)
MAX_TEST_PATHS, MAX_CYCLES = 4096, 100
MAX_RESULTS_BYTES = 1 << 28  #: heldout.json is read back only up to this size
#: the robots with a closed-path distribution
ROBOTS = ("planar3r", "puma560", "panda")
#: seed and size of the training-distribution sample the ``ej-ritz-paths`` maps are fitted on
FIT_SEED, FIT_PATHS = 1, 256
#: seed and size of the training paths the planner labels for the amortised models
LABEL_SEED, LABEL_PATHS = 2, 32
#: constant blends alpha J^E# + (1 - alpha) J^DC# scored beside the others
BLENDS = (0.25, 0.5, 0.75)
#: the test sets: seed, spread of the joint displacements, families
TEST_SETS = {s.name: (s.seed, s.spread, s.families) for s in HELDOUT_SETS}  # heldout-v1
#: each robot's least scale-invariant extended margin of the guard (:func:`extended_margin`),
#: chosen on validation paths (:mod:`~..studies.validation`, ``docs/results/validation.json``)
GUARD_MARGIN = {"planar3r": 0.0, "puma560": 0.02, "panda": 0.0}
#: the guard's fallbacks, in order: untrained methods, the first whose rehearsal passes runs
FALLBACKS = ("ej-ritz", "ej-ritz-poly2", "ej-ritz-pinv", "pinv")
#: the guarded amortised model each robot's rows are compared with, chosen on the same paths
BEST_AMORTIZED = {"planar3r": "amortized-knn+guard", "puma560": "amortized-grad+guard",
                  "panda": "amortized-ridge+guard"}
PROTOCOL = "ikgym.heldout/2"
COLUMNS = ("method", "seeds", "failure_rate", "failure_ci95", "leakage_median",
           "median_ci95", "vs_ritz", "vs_planner", "vs_best_amortized", "leakage_closed",
           "drift_K_median", "gain_median", "leaves_box", "fell_back", "pareto")
#: the paired comparisons of every row: (row field, reference method or None for the best
#: amortised model)
REFERENCES = (("vs_ritz", "ej-ritz"), ("vs_planner", "planner"), ("vs_best_amortized", None))


@dataclass(frozen=True)
class HeldoutMethod:
    """One method on the held-out set.

    ``kind``: ``fixed`` (the inverse, for "ej" the map ``ritz``, zero residual), ``planner``
    (per path, :func:`~.planner.plan` in the chart of ``ritz`` and ``kappa``), ``chart`` (the
    residuals ``z`` given per test path, in that chart), ``blend`` or ``agent``.
    """

    name: str
    kind: str = "fixed"
    inverse: str = "ej"
    ritz: dict | None = None  #: AugmentingMap.to_dict()
    alpha: float | None = None
    kappa: float | None = None
    z: tuple | None = None  #: kind "chart": one z per test path
    agent: PathAgent | None = None
    cost: dict = field(default_factory=dict, compare=False)  #: compute (labels, training, ...)

    @property
    def group(self) -> str | None:
        return None if self.agent is None else self.agent.group

    def spec(self) -> dict:
        """What the results depend on (no costs, the agent as the hashes of its card and
        weights)."""
        d = asdict(self)
        d.pop("cost")
        d.pop("z")
        if self.agent is not None:
            d["agent"] = {"card_sha256": hashlib.sha256(self.agent.card_text.encode()).hexdigest(),
                          "weights_sha256": self.agent.card.get("weights_sha256")}
        return d


def _chart(method: HeldoutMethod, robot: str) -> ResidualChart:
    assert method.ritz is not None
    return ResidualChart(AugmentingMap.from_dict(method.ritz),
                         method.kappa or RESIDUAL_BOX[robot])


def agent_map(method: HeldoutMethod, env, ritz: AugmentingMap, robot: str) -> AugmentingMap:
    """The map an episode-mode agent chooses on the path it observes at reset."""
    assert method.agent is not None
    card = method.agent.card
    model = load_policy(method.agent.folder, method.agent.card_text)
    obs, _ = env.reset(seed=0)
    action = np.clip(np.asarray(model.predict(obs, deterministic=True)[0], float), -1, 1)
    if card.get("kappa") is not None:
        return ResidualChart(ritz, float(card["kappa"])).map(action)
    c = ritz.coefficients + card["residual_scale"] * action.reshape(ritz.coefficients.shape)
    return AugmentingMap(ritz.basis, c)


def score_unit(robot: str, method: HeldoutMethod, path: dict, cycles: int,
               index: int = 0) -> dict:
    """One (method, test path) unit: leakage, drift, the rehearsal's closure, the extended
    margin, the residual z it ran and what happened. Picklable."""
    p = ClosedPath.from_dict(path)
    r = make_robot(robot)
    ritz = AugmentingMap.from_dict(method.ritz) if method.ritz else None
    card = method.agent.card if method.agent else {}
    basis = card.get("basis")
    extra: dict = {}
    z = None
    policy: ConstantPolicy | None = None
    if method.kind == "blend" or basis == "blend":
        env = make_env(robot, p, ritz, cycles, **blend_kwargs())
        if method.alpha is not None:
            policy = ConstantPolicy([2 * method.alpha - 1])
    elif basis == "step":
        env = make_env(robot, p, ritz, cycles, inverse="ej", residual_mode="step",
                       residual_scale=card["residual_scale"])
    else:  # one map per path: fixed, planned, predicted or an episode agent's decision
        run_map = ritz
        if method.kind == "planner":
            found = plan(r, _chart(method, robot), p)
            z = found.z
            extra = found.record()
        elif method.kind == "chart":
            assert method.z is not None
            z = np.asarray(method.z[index], dtype=float)
        elif method.kind == "agent":
            assert ritz is not None
            decide = make_env(robot, p, ritz, 1, inverse="ej", residual_mode="episode",
                              residual_scale=card["residual_scale"])
            run_map = agent_map(method, decide, ritz, robot)
            z = run_map.coefficients.ravel()
        if z is not None and method.kind != "agent":
            run_map = _chart(method, robot).map(z)
        env = make_env(robot, p, run_map, cycles, inverse=method.inverse)
    run: ConstantPolicy | AgentPathPolicy
    if method.agent is not None and basis in ("blend", "step"):
        run = AgentPathPolicy(load_policy(method.agent.folder, method.agent.card_text))
    else:
        run = policy or ConstantPolicy(np.zeros(env.action_space.shape))
    t0 = time.perf_counter()
    trace = rollout(env, run)
    inner = env.unwrapped
    steps = int(round(inner.period / inner.dt))
    margin = None
    if inner.inverse.name == "ej" and basis != "step":
        margin = extended_margin(r, inner.inverse.map, trace.q[: steps + 1])
    box = fitting_box(robot)
    leaves = bool(np.any((trace.q < np.asarray(box.lo)) | (trace.q > np.asarray(box.hi))))
    return {"leakage": float(np.mean(trace.leakage[1:])),
            "drift_K": float(np.linalg.norm(trace.q[-1] - trace.q[0])),
            "cycles": int(trace.closures.size),
            "closure_1": float(trace.closures[0]) if trace.closures.size else None,
            "singular": trace.singular is not None or trace.diverged is not None,
            "margin": margin, "leaves_box": leaves,
            "z": None if z is None else np.asarray(z, dtype=float).tolist(),
            **extra, "seconds": time.perf_counter() - t0}


def score_rows(robot: str, method: HeldoutMethod, paths: list[dict], cycles: int,
               indices: list[int] | None = None, plant: str | None = None) -> list[dict]:
    """:func:`score_unit` of (method, paths[j]) for every j, the paths as the rows of one
    vector env (:func:`~.batch.run_rows`); ``indices`` are the paths' places in the test set
    (the ``chart`` residuals). ``seconds`` is the run's time per row. ``plant``: the robot the
    env runs, when it is not the model ``robot`` the methods plan and were fitted with (model
    mismatch: the leakage is the plant's). Picklable."""
    ps = [ClosedPath.from_dict(p) for p in paths]
    indices = list(range(len(ps))) if indices is None else list(indices)
    r = make_robot(robot)
    ritz = AugmentingMap.from_dict(method.ritz) if method.ritz else None
    card = method.agent.card if method.agent else {}
    basis = card.get("basis")
    extra: list[dict] = [{} for _ in ps]
    zs: list = [None] * len(ps)
    kwargs: dict = {"ritz_map": ritz}
    rows = [Row(p) for p in ps]
    model = None
    if method.agent is not None and basis in ("blend", "step"):
        model = load_policy(method.agent.folder, method.agent.card_text)
    if method.kind == "blend" or basis == "blend":
        kwargs.update(blend_kwargs())
        if method.alpha is not None:
            rows = [Row(p, action=np.array([2 * method.alpha - 1])) for p in ps]
    elif basis == "step":
        kwargs.update(inverse="ej", residual_mode="step", residual_scale=card["residual_scale"])
    elif method.kind in ("planner", "chart", "agent"):
        maps = []
        for j, p in enumerate(ps):
            if method.kind == "planner":
                found = plan(r, _chart(method, robot), p)
                zs[j] = found.z
                extra[j] = found.record()
            elif method.kind == "chart":
                assert method.z is not None
                zs[j] = np.asarray(method.z[indices[j]], dtype=float)
            if method.kind == "agent":
                assert ritz is not None
                decide = make_env(robot, p, ritz, 1, inverse="ej", residual_mode="episode",
                                  residual_scale=card["residual_scale"])
                maps.append(agent_map(method, decide, ritz, robot))
                zs[j] = maps[-1].coefficients.ravel()
            else:
                maps.append(_chart(method, robot).map(zs[j]))
        rows = [Row(p, mp) for p, mp in zip(ps, maps, strict=True)]
        kwargs = {"base": ritz}
    else:
        kwargs["inverse"] = method.inverse
    policy = None if model is None else (
        lambda obs: model.predict(obs, deterministic=True)[0])
    t0 = time.perf_counter()
    found_rows = run_rows(make_robot(plant) if plant else r, rows, cycles, policy=policy,
                          **kwargs)
    seconds = (time.perf_counter() - t0) / max(len(ps), 1)
    return [{**u, "z": None if z is None else np.asarray(z, dtype=float).tolist(), **e,
             "seconds": seconds} for u, z, e in zip(found_rows, zs, extra, strict=True)]


def make_env(robot, path, ritz_map, cycles, **kwargs):
    from ..paths.path_env import make_path_env

    return make_path_env(robot, path=path, ritz_map=ritz_map, cycles=cycles, **kwargs)


class AgentPathPolicy:
    def __init__(self, model):
        self.model = model

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self.model.predict(observation, deterministic=deterministic)


def label_unit(robot: str, ritz: dict, kappa: float, path: dict) -> dict:
    """The planner's label z* of one training path (surrogate only), with its restarts and
    their spread. Picklable."""
    found = plan(robot, ResidualChart(AugmentingMap.from_dict(ritz), kappa),
                 ClosedPath.from_dict(path), measure=False)
    record = found.record()
    return {"z": found.z.tolist(), "surrogate": found.surrogate, "seconds": found.seconds,
            **{k: record[k] for k in ("planner", "evaluations", "restarts", "spread")}}


def guard_passes(unit: dict, margin: float) -> bool:
    """The guard (module docstring) on a unit's rehearsal cycle."""
    return (unit["closure_1"] is not None and unit["closure_1"] < CLOSURE
            and (unit["margin"] is None or unit["margin"] >= margin))


def guarded(unit: dict, chain: list[tuple[str, dict]], margin: float) -> dict:
    """The unit under the guard: itself if it passes, else the unit of the first method of
    ``chain`` ((name, unit) of the same path, :data:`FALLBACKS` in order) that passes the
    same rehearsal; a failure when none does (``fallback`` None)."""
    if guard_passes(unit, margin):
        return {**unit, "fell_back": False, "fallback": None}
    for name, fallback in chain:
        if guard_passes(fallback, margin):
            return {**fallback, "fell_back": True, "fallback": name, "z": None}
    return {**unit, "fell_back": True, "fallback": None, "failed": True, "z": None}


# -- the cache, read back as untrusted input ----------------------------------------------------
def unit_key(kind: str, robot: str, spec: dict, path: dict, cycles: int, z=None,
             plant: str | None = None) -> str:
    """Everything a unit depends on: the protocol, robot, the method's definition (map, blend,
    box, the agent's card and weights), the path itself, the cycles and the residual; for the
    planner's units and labels also the planner's definition (:func:`~.planner.budget`, with
    its version :data:`~.planner.PLANNER`), so a cached plan of another definition is never
    served; and the plant the env runs when it is not the model (model mismatch)."""
    data = {"protocol": PROTOCOL, "kind": kind, "robot": robot, "method": spec, "path": path,
            "cycles": cycles, "z": None if z is None else np.asarray(z, float).tolist()}
    if plant is not None:
        data["plant"] = plant
    if kind == "label" or spec.get("kind") == "planner":
        data["planner"] = budget()
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:32]


def _number(x, lo=-math.inf, hi=math.inf, optional=False) -> bool:
    return optional if x is None else json_number(x, lo, hi)


def _vector(z, optional=False) -> bool:
    if z is None:
        return optional
    return isinstance(z, list) and len(z) <= 4096 and all(_number(x, -1e6, 1e6) for x in z)


def _plan_fields(u: dict) -> bool:
    """Whether a planner unit's or label's restarts and spread (when present) are what
    :meth:`~.planner.Plan.record` writes."""
    restarts, sp = u.get("restarts"), u.get("spread")
    if restarts is not None:
        if not isinstance(restarts, list) or len(restarts) > 4096:
            return False
        for r in restarts:
            if not (isinstance(r, dict) and _vector(r.get("start")) and _vector(r.get("z"))
                    and _number(r.get("surrogate"), 0, optional=True)
                    and _number(r.get("env"), 0, optional=True)
                    and isinstance(r.get("iterations"), int)
                    and not isinstance(r.get("iterations"), bool)
                    and 0 <= r["iterations"] <= 10**6):
                return False
    if sp is not None:
        counts = ("starts", "at_best", "infeasible")
        if not (isinstance(sp, dict) and sp.get("of") in ("env", "surrogate")
                and all(isinstance(sp.get(c), int) and not isinstance(sp.get(c), bool)
                        and 0 <= sp[c] <= 4096 for c in counts)
                and all(_number(sp.get(c), 0, optional=True)
                        for c in ("best", "median", "worst"))):
            return False
    return True


def check_unit(u, label: bool = False) -> bool:
    """Whether a cached unit has the fields, types and ranges a computed one has."""
    if not isinstance(u, dict) or not isinstance(u.get("key"), str):
        return False
    if not _vector(u.get("z"), optional=True) or not _plan_fields(u):
        return False
    z = u.get("z")
    if label:
        return isinstance(z, list) and _number(u.get("surrogate"), 0) \
            and _number(u.get("seconds"), 0)
    return (_number(u.get("leakage"), 0) and _number(u.get("drift_K"), 0)
            and isinstance(u.get("cycles"), int) and 0 <= u["cycles"] <= MAX_CYCLES
            and _number(u.get("closure_1"), 0, optional=True)
            and isinstance(u.get("singular"), bool) and isinstance(u.get("leaves_box"), bool)
            and _number(u.get("margin"), 0, 1e3, optional=True) and _number(u.get("seconds"), 0))


def skip(skipped: dict | None, what: str, reason: str) -> None:
    """Record in ``skipped`` ({what: reason}) that ``what`` (an agent folder, a results file)
    was not used, and why; warn if there is no record to keep it in."""
    if skipped is None:
        warnings.warn(f"skipping {what}: {reason}", stacklevel=3)
    else:
        skipped[what] = reason


def read_results(out: Path, skipped: dict | None = None) -> dict:
    """What ``<out>/heldout.json`` holds ({} before the first run), size-bounded and read
    without blocking on a FIFO; a file of another schema is reused for nothing, which is
    recorded in ``skipped`` (:func:`skip`)."""
    file = Path(out) / "heldout.json"
    if not file.exists():
        return {}
    data = read_bounded(file, MAX_RESULTS_BYTES, "heldout.json")
    try:
        results = json.loads(data)
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as err:
        raise ValueError(f"{file} is not valid JSON ({err}); move it away") from None
    if not isinstance(results, dict) or results.get("schema") != PROTOCOL:
        skip(skipped, str(file), f"not of schema {PROTOCOL!r}; nothing reused from it")
        return {}
    return results


def cached_units(results: dict, robot: str) -> tuple[dict, dict, int]:
    """({key: unit}, {key: label}, rejected): the cached results of ``robot`` that pass
    :func:`check_unit` (the others are recomputed)."""
    units: dict = {}
    labels: dict = {}
    rejected = 0
    mine = results.get(robot)
    if not isinstance(mine, dict):
        return units, labels, 0
    sets = mine["sets"] if isinstance(mine.get("sets"), dict) else {}
    for data in sets.values():
        per_path = data.get("per_path") if isinstance(data, dict) else None
        for lst in (per_path.values() if isinstance(per_path, dict) else []):
            for u in (lst if isinstance(lst, list) else []):
                if check_unit(u):
                    units[u["key"]] = u
                else:
                    rejected += 1
    stored = mine.get("labels")
    stored = stored.get("units") if isinstance(stored, dict) else None
    for u in stored if isinstance(stored, list) else []:
        if check_unit(u, label=True):
            labels[u["key"]] = u
        else:
            rejected += 1
    return units, labels, rejected


# -- the methods --------------------------------------------------------------------------------
def baselines(robot: str) -> tuple[list[HeldoutMethod], dict]:
    """The untrained methods that need no labels, and what the distribution fits were fitted
    on."""
    r = make_robot(robot)
    maps = {m.name: m.ritz_map(r, FIT_TOL) for m in BASELINES.values()}
    methods = [HeldoutMethod(m.name, "fixed", m.inverse, None if mp is None else mp.to_dict())
               for m, mp in zip(BASELINES.values(), maps.values(), strict=True)]
    linear, poly = maps["ej-ritz"], maps["ej-ritz-poly2"]
    assert linear is not None and poly is not None
    box = fitting_box(robot)
    train = PathSampler(r, linear, box).sample(np.random.default_rng(FIT_SEED), FIT_PATHS)
    fits: dict = {"seed": FIT_SEED}
    for name, start, basis, degree in (("ej-ritz-paths", linear, "linear", 1),
                                       ("ej-ritz-paths-poly2", poly, "polynomial", 2)):
        try:
            fitted, info = fit_over_paths(r, train, start, box, basis, degree)
        except ValueError as err:
            fits[name] = {"error": str(err)}
            continue
        methods.append(HeldoutMethod(name, ritz=fitted.to_dict()))
        fits[name] = {**info, "c": fitted.coefficients.ravel().tolist()}
    methods.append(planner_method(robot, linear))
    methods += [HeldoutMethod(f"blend-{al:g}", "blend", "blend", alpha=al) for al in BLENDS]
    return methods, fits


def planner_method(robot: str, ritz: AugmentingMap | None = None) -> HeldoutMethod:
    """The ``planner`` method of ``robot``: :func:`~.planner.plan` in the chart of the linear
    Ritz map ``ritz`` (fitted here when not given) and the robot's residual box."""
    if ritz is None:
        ritz = BASELINES["ej-ritz"].ritz_map(make_robot(robot), FIT_TOL)
        assert ritz is not None
    return HeldoutMethod("planner", "planner", ritz=ritz.to_dict(), kappa=RESIDUAL_BOX[robot])


def agent_methods(agents_dir, robot: str, skipped: dict | None = None) -> list[HeldoutMethod]:
    """The path agents of ``robot`` in ``agents_dir`` as methods; the folders skipped, and why,
    recorded in ``skipped`` (:func:`skip`)."""
    agents, why = scan(agents_dir, robot)
    for folder, reason in why.items():
        skip(skipped, folder, reason)
    return [HeldoutMethod(a.name, "agent", ritz=a.card["ritz_map"], agent=a,
                          cost={k: a.card.get(k) for k in ("decisions", "env_steps",
                                                           "wall_time_s")})
            for a in agents]


# -- the test sets ------------------------------------------------------------------------------
def test_set_for(out: Path, robot: str, count: int, name: str = "model",
                 given=None) -> tuple[list[ClosedPath], Path]:
    """The held-out paths of set ``name``: ``given`` (a file), or
    ``<out>/heldout_paths_<robot>[_<name>].json`` (created on first use)."""
    suffix = "" if name == "model" else f"_{name}"
    path = Path(given) if given else out / f"heldout_paths_{robot}{suffix}.json"
    if path.exists():
        paths = load_paths(path, robot, MAX_TEST_PATHS)
        if not given and len(paths) != count:
            raise ValueError(f"{path} holds {len(paths)} paths, not {count}; ask for "
                             f"{len(paths)} paths (--paths, --heldout) or delete it")
        return paths, path
    if given:
        raise ValueError(f"no test set at {str(path)!r}")
    seed, spread, families = TEST_SETS[name]
    r = make_robot(robot)
    sampler = PathSampler(r, region=fitting_box(robot), spread=spread, families=families)
    paths = sampler.sample(np.random.default_rng(seed), count)
    save_paths(path, robot, paths, seed)
    return paths, path


# -- rows and statistics ------------------------------------------------------------------------
def _values(units: list[list[dict]], key: str) -> np.ndarray:
    return np.array([[u[key] for u in seed] for seed in units], dtype=float)


def leakage_differences(units: list[dict], reference: list[dict]) -> np.ndarray:
    """|delta - delta_ref| / |delta_ref|, unit by unit, of two runs of the same units."""
    if len(units) != len(reference):
        raise ValueError(f"{len(units)} units against {len(reference)}: not the same units")
    a, b = _values([units], "leakage")[0], _values([reference], "leakage")[0]
    return np.abs(a - b) / np.maximum(np.abs(b), 1e-300)


@dataclass(frozen=True)
class Endpoints:
    """A method's runs on one test set as the primary endpoints read them, (seeds, paths) each:
    ``failed`` (:func:`~..protocol.endpoints.failed`) and ``leakage`` (+inf for a run that
    stopped, :func:`~..protocol.endpoints.median_leakage`). Per path, a method with seeds
    fails when more than half of them do, and its leakage is their median."""

    failed: np.ndarray
    leakage: np.ndarray

    @classmethod
    def of(cls, units: list[list[dict]]) -> Endpoints:
        return cls(np.array([[endpoints.failed(u) for u in s] for s in units]),
                   np.array([endpoints.median_leakage(s) for s in units]))

    @property
    def path_failed(self) -> np.ndarray:
        return self.failed.mean(axis=0) > 0.5

    @property
    def path_leakage(self) -> np.ndarray:
        return np.median(self.leakage, axis=0)

    def versus(self, other: Endpoints) -> dict:
        return statistics.paired_paths(self.path_leakage, self.path_failed,
                                       other.path_leakage, other.path_failed)


def finite_or_none(x) -> float | None:
    """``x`` as a float, None if it is not finite (a JSON result holds finite numbers only)."""
    return float(x) if np.isfinite(x) else None


@dataclass(frozen=True)
class Named:
    """A method as :func:`summarise` reads it: its name and agent group."""

    name: str
    group: str | None = None


def methods_of(data: dict) -> list[Named]:
    """The methods of a scored set (``rows``, ``per_path``), in their order, each with its
    group (an agent seed's group is the row its name extends: ``ppo-linear-s3`` of
    ``ppo-linear``)."""
    rows = [r["method"] for r in data["rows"] if not r["method"].endswith("+guard")]
    out = []
    for name in data["per_path"]:
        group = name if name in rows else next(g for g in rows if name.startswith(g + "-"))
        out.append(Named(name, None if group == name else group))
    return out


def groups_of(methods) -> dict[str, list[str]]:
    """{row: its members' names}: an agent group's seeds, or the method itself."""
    groups: dict[str, list[str]] = {}
    for m in methods:
        groups.setdefault(m.group or m.name, []).append(m.name)
    return groups


def summarise(per_path: dict[str, list[dict]], methods, path_index: np.ndarray,
              margin: float, best_amortized: str | None = None) -> list[dict]:
    """One row per method and per agent group, each unguarded and ``+guard`` (the fallbacks
    :data:`FALLBACKS` that ``per_path`` holds, in order): the primary endpoints with their
    95 % intervals (failure rate: hierarchical bootstrap over paths and seeds; median: over
    paths) and the paired tests against ``ej-ritz``, the planner and ``best_amortized``
    (:data:`REFERENCES`); then the secondary figures. No figure averages a failing run's
    leakage."""
    chain = [f for f in FALLBACKS if f in per_path]
    runs = {}
    for name, members in groups_of(methods).items():
        raw = [per_path[n] for n in members]
        runs[name] = raw
        runs[name + "+guard"] = [
            [guarded(u, [(f, per_path[f][i]) for f in chain if f != name], margin)
             for i, u in enumerate(seed)] for seed in raw]
    ends = {name: Endpoints.of(units) for name, units in runs.items()}
    names = {column: best_amortized if ref is None else ref for column, ref in REFERENCES}
    refs = {column: ends.get(name) if name else None for column, name in names.items()}
    L_ritz, L_plan = ends["ej-ritz"].path_leakage, ends["planner"].path_leakage
    rows = []
    for name, units in runs.items():
        e = ends[name]
        L = e.path_leakage
        medians = np.median(L[path_index], axis=1)
        lo, hi = np.quantile(medians, [0.025, 0.975], method="inverted_cdf")
        rate, f_lo, f_hi = statistics.interval(e.failed.astype(float), path_index)
        closed = _values(units, "leakage")[~e.failed]
        with np.errstate(invalid="ignore", divide="ignore"):
            den = L_ritz - L_plan
            gain = np.where(den > 0, (L_ritz - L) / np.where(den > 0, den, 1), np.nan)
        drift = np.array([[math.inf if u["drift_K"] is None else u["drift_K"] for u in s]
                          for s in units])
        row: dict = {"method": name, "seeds": len(units) if len(units) > 1 or
               name.split("+")[0] not in per_path else None,
               "failure_rate": rate, "failure_ci95": [f_lo, f_hi],
               "leakage_median": finite_or_none(np.median(L)),
               "median_ci95": [finite_or_none(lo), finite_or_none(hi)],
               "leakage_closed": float(closed.mean()) if closed.size else None,
               "closed_runs": int(closed.size),
               "drift_K_median": finite_or_none(np.median(np.median(drift, axis=0))),
               "gain_median": finite_or_none(np.nanmedian(gain)) if (~np.isnan(gain)).any()
               else None,
               "leaves_box": float(np.mean([[u["leaves_box"] for u in s] for s in units]))}
        for column, ref in refs.items():
            if ref is not None and names[column] != name:
                row[column] = {"method": names[column], **e.versus(ref)}
        if name.endswith("+guard"):
            fallbacks = [u["fallback"] for s in units for u in s if u["fell_back"]]
            row["fell_back"] = len(fallbacks) / sum(map(len, units))
            row["fallbacks"] = {f or "none": fallbacks.count(f) / sum(map(len, units))
                                for f in dict.fromkeys(fallbacks)}
        rows.append(row)
    for r in rows:
        r["robot"] = "-"
    for r, front in zip(rows, pareto_fronts(rows, ("failure_rate", "leakage_median")),
                        strict=True):
        r["pareto"] = "*" if front == 1 else ""
        del r["robot"]
    return rows


def table(rows: list[dict], columns=COLUMNS) -> list[str]:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    return lines + ["| " + " | ".join(fmt(r.get(c)) for c in columns) + " |" for r in rows]


def markdown(robot: str, data: dict) -> str:
    meta = data["meta"]
    lines = []
    for name, s in data["sets"].items():
        lines += [f"## {robot}, {name} test set: {s['paths']} held-out paths, {meta['cycles']} "
                  f"cycles each", "", *table(s["rows"]), ""]
    return "\n".join(lines)


def planner_costs(plans: list[dict]) -> dict:
    """The planner's compute per path over a test set, and how its restarts agreed: the median
    number of starts that reached the best (:func:`~.planner.spread`) and the fraction of paths
    whose best only one start reached."""
    spreads = [u["spread"] for u in plans if isinstance(u.get("spread"), dict)]
    out = {"seconds_per_path": float(np.mean([u["planner_seconds"] for u in plans])),
           "evaluations_per_path": float(np.mean([u["evaluations"] for u in plans])),
           "on_box": float(np.mean([u["on_box"] for u in plans]))}
    if spreads:
        out.update(starts=int(max(s["starts"] for s in spreads)),
                   at_best_median=float(np.median([s["at_best"] for s in spreads])),
                   single_start=float(np.mean([s["at_best"] <= 1 for s in spreads])))
    return out


# -- the run ------------------------------------------------------------------------------------
def score(robot: str, agents_dir, out: Path, count: int = TEST_PATHS, cycles: int = CYCLES,
          executor: str = "local", workers: int | None = None, address: str | None = None,
          test_file=None, methods: list[str] | None = None, progress: bool = True,
          results: dict | None = None, checkpoint=None, skipped: dict | None = None,
          sets: dict | None = None, plant: str | None = None) -> tuple[list[dict], dict, dict]:
    """Score every method on both test sets without writing results: (rows of the ``model``
    set, meta, results); ``results`` (default :func:`read_results` of ``out``) updated.
    ``sets`` ({name: paths file}) scores those paths instead of the test sets (the validation
    paths, :mod:`~..studies.validation`); the rows returned are the first set's. ``plant``: the
    robot every env runs while the methods plan, fit and learn with ``robot`` (model mismatch,
    :mod:`~..studies.mismatch`).
    ``checkpoint(results)`` is called with what is computed so far (the labels, then each
    finished set, marked ``"partial"``), so an interrupted run resumes from it.

    What was not used, and why (agent folders that fail their checks or whose policy does not
    load in the worker, a results file of another schema) is ``meta["skipped"]``, added to
    ``skipped``, or warned about if that is None."""
    if robot not in ROBOTS:
        raise ValueError(f"held-out paths exist for {', '.join(ROBOTS)}, not {robot!r}")
    count = positive_int(count, "paths", maximum=MAX_TEST_PATHS)
    cycles = positive_int(cycles, "cycles", maximum=MAX_CYCLES)
    t0 = time.perf_counter()
    notes: dict[str, str] = {}  # {agent folder or file: why it was not used}
    previous = read_results(out, notes) if results is None else results
    cache, label_cache, rejected = cached_units(previous, robot)
    if sets is None:
        paths_of = {name: test_set_for(out, robot, count, name,
                                       test_file if name == "model" else None)
                    for name in TEST_SETS}
    else:
        paths_of = {name: (load_paths(file, robot, MAX_TEST_PATHS), Path(file))
                    for name, file in sets.items()}
    base, fits = baselines(robot)
    base += agent_methods(agents_dir, robot, notes)
    if methods:
        keep = {*FALLBACKS, "planner", *methods}
        base = [m for m in base if m.name in keep or m.group in keep]
    planner = next(m for m in base if m.kind == "planner")
    assert planner.ritz is not None and planner.kappa is not None
    r = make_robot(robot)
    train = PathSampler(r, region=fitting_box(robot)).sample(
        np.random.default_rng(LABEL_SEED), LABEL_PATHS)
    computed = 0
    with make_executor(executor, workers, address) as runner:
        keys = [unit_key("label", robot, planner.spec(), p.to_dict(), 1) for p in train]
        todo = [i for i, k in enumerate(keys) if k not in label_cache]
        new = run_units(runner, [(label_unit, (robot, planner.ritz, planner.kappa,
                                               train[i].to_dict())) for i in todo], progress,
                        f"ikgym heldout {robot} labels")
        for i, u in zip(todo, new, strict=True):
            label_cache[keys[i]] = {**u, "key": keys[i]}
        labels = [label_cache[k] for k in keys]
        previous["schema"] = PROTOCOL
        # the earlier sets stay in the file until this run replaces them: an interrupted run
        # loses none of the units they cache
        mine = previous.get(robot)
        earlier = mine.get("sets") if isinstance(mine, dict) else None
        partial: dict = {"meta": {"partial": True},
                         "sets": dict(earlier) if isinstance(earlier, dict) else {},
                         "labels": {"units": labels, "seed": LABEL_SEED}}
        if checkpoint is not None:
            checkpoint({**previous, robot: partial})
        Z = np.array([u["z"] for u in labels])
        label_seconds = float(sum(u["seconds"] for u in labels))
        chart = _chart(planner, robot)
        out_sets: dict[str, dict] = {}
        rows_of: dict[str, list[dict]] = {}
        for set_name, (paths, file) in paths_of.items():
            am = amortize(r, chart, train, Z, paths)
            chosen = list(base)
            if not methods or any(n.startswith("amortized") for n in methods):
                chosen += [HeldoutMethod(f"amortized-{n}", "chart", ritz=planner.ritz,
                                         kappa=planner.kappa, z=tuple(map(tuple, v["z"])),
                                         cost={"label_seconds": label_seconds * v["uses_labels"],
                                               "train_seconds": v["train_seconds"],
                                               "infer_seconds_per_path":
                                                   v["infer_seconds_per_path"]})
                           for n, v in am.items()]
            jobs, where = [], []
            per_path: dict[str, list] = {m.name: [None] * len(paths) for m in chosen}
            for m in chosen:
                pending = []
                for i, p in enumerate(paths):
                    key = unit_key("unit", robot, m.spec(), p.to_dict(), cycles,
                                   None if m.z is None else m.z[i], plant)
                    if key in cache:
                        per_path[m.name][i] = cache[key]
                    else:
                        pending.append((i, key))
                # a method's paths are the rows of one vector env; the planner plans per path
                parts = [[t] for t in pending] if m.kind == "planner" else [pending]
                for part in filter(None, parts):
                    jobs.append((score_rows, (robot, m, [paths[i].to_dict() for i, _ in part],
                                              cycles, [i for i, _ in part], plant)))
                    where.append((m.name, part))
            agents = {m.name: m.agent for m in chosen if m.agent is not None}
            new = run_units(runner, jobs, progress, f"ikgym heldout {robot} {set_name}",
                            {j for j, (name, _) in enumerate(where) if name in agents})
            failed = {name: str(found) for (name, _), found in zip(where, new, strict=True)
                      if isinstance(found, Exception)}
            for name, reason in failed.items():  # the agent is dropped from every set
                notes[agents[name].folder] = reason
                del per_path[name]
            chosen = [m for m in chosen if m.name not in failed]
            base = [m for m in base if m.name not in failed]
            for (name, part), found in zip(where, new, strict=True):
                if name not in failed:
                    for (i, key), u in zip(part, found, strict=True):
                        per_path[name][i] = {**u, "key": key}
                    computed += len(part)
            index = statistics.path_replicates(len(paths))
            rows = summarise(per_path, chosen, index, GUARD_MARGIN[robot], BEST_AMORTIZED[robot])
            costs = {m.name: m.cost for m in chosen if m.cost}
            costs["planner"] = planner_costs(per_path["planner"])
            rows_of[set_name] = rows
            out_sets[set_name] = {
                "paths": len(paths), "test_set": str(file),
                "test_set_sha256": hashlib.sha256(Path(file).read_bytes()).hexdigest(),
                "families": {f: sum(p.family == f for p in paths) for f in FAMILIES},
                "rows": rows, "costs": costs, "per_path": per_path}
            partial["sets"][set_name] = out_sets[set_name]
            if checkpoint is not None:
                checkpoint({**previous, robot: partial})
        workers = runner.workers
    meta: dict = {"robot": robot, "paths": count, "cycles": cycles, "protocol": PROTOCOL,
            "guard_margin": GUARD_MARGIN[robot], "fallbacks": list(FALLBACKS),
            "best_amortized": BEST_AMORTIZED[robot], "plant": plant, "closure": CLOSURE,
            "planner": budget(), "kappa": planner.kappa,
            "chart_dimensions": chart.k, "fit_tol": FIT_TOL, "distribution_fits": fits,
            "label_paths": {"seed": LABEL_SEED, "paths": LABEL_PATHS,
                            "seconds": label_seconds,
                            "on_box": float(np.mean(np.abs(Z).max(axis=1) >= 0.999))},
            "units_computed": computed, "cache_rejected": rejected, "executor": executor,
            "workers": workers, "seconds": round(time.perf_counter() - t0, 2),
            "test_set": next(iter(paths_of.values()))[1].as_posix(), "skipped": notes}
    for what, reason in notes.items():
        skip(skipped, what, reason)
    previous["schema"] = PROTOCOL
    previous[robot] = {"meta": meta, "sets": out_sets,
                       "labels": {"units": labels, "seed": LABEL_SEED}}
    return next(iter(rows_of.values())), meta, previous


def files(results: dict) -> dict[str, str]:
    """heldout.json and heldout.md of ``results``; a robot whose entry is not a complete run's
    (an interrupted run's checkpoint, or a hand-edited file read back) is named in heldout.md,
    not rendered."""
    def section(robot: str) -> str:
        try:
            if not results[robot]["meta"].get("partial"):
                return markdown(robot, results[robot])
        except (KeyError, TypeError, ValueError, IndexError, AttributeError):
            pass
        return (f"## {printable(robot, 40)}: no complete results in heldout.json (an "
                f"interrupted run?); run ikgym heldout for it\n")

    return {"heldout.json": json.dumps(results, indent=1) + "\n",
            "heldout.md": "\n".join(section(r) for r in results if r != "schema")}


def heldout(robot: str = "planar3r", agents_dir="results/paths", out="results",
            count: int = TEST_PATHS, cycles: int = CYCLES, executor: str = "local",
            workers: int | None = None, address: str | None = None, test_file=None,
            methods: list[str] | None = None, progress: bool = True,
            force_workers: bool = False) -> tuple[list[dict], dict]:
    """Score every method on the held-out paths; writes heldout.{json,md} to ``out`` (under the
    folder's lock). ``workers`` (default: up to 2) may not exceed the cores of the machine
    unless ``force_workers``, as in ``ikgym bench``. What was not used, and why, is
    ``meta["skipped"]`` ({agent folder or file: reason})."""
    workers = check_workers(workers, force_workers)
    out = output_folder(out)
    def save(results):
        write_atomic(out / "heldout.json", json.dumps(results, indent=1) + "\n")

    with folder_lock(out, "ikgym heldout"):
        rows, meta, results = score(robot, agents_dir, out, count, cycles, executor, workers,
                                    address, test_file, methods, progress, checkpoint=save,
                                    skipped={})  # not warned: returned in meta["skipped"]
        raise_received()  # a signal a library dropped: the files are not written
        for name, text in files(results).items():
            write_atomic(out / name, text)
    return rows, meta
