"""The held-out benchmark: every method on closed paths it has not seen.

Scores, per method and robot, over the fixed test set (:func:`~.paths.test_set`, saved as
``heldout_paths_<robot>.json`` beside the leaderboard and reused from there), each path followed
for ``cycles`` closed cycles in :class:`~.path_env.PathCycleEnv`:

``heldout_leakage``
    the mean over test paths of the mean leakage delta along the path;
``heldout_drift_K``
    the mean over test paths of |q(end of cycle K) - q(0)| (repeatability);
``oracle_fraction``
    (L_ritz - L) / (L_ritz - L_oracle): the share of the per-path oracle's leakage gain over
    the linear Ritz map (box fit, zero residual) that the method captures (1: as good as the best
    constant residual chosen with hindsight on each path; 0: no better than the Ritz map;
    negative: worse);
``leakage_median``
    the median over test paths (the mean is dominated by the few paths that pass close to an
    extended singularity);
``unclosed``, ``failures``
    how many test paths (summed over seeds) end further than 1e-3 rad from q(0) after K cycles
    (not repeatable there), and how many runs stopped at a singularity.

Methods: every baseline of the leaderboard (:data:`~..methods.BASELINES`: the Ritz maps with
no training, ``ej-ritz``, ``ej-ritz-poly2``, ..., and the plain inverses),
the same functional fitted over the training paths' distribution (``ej-ritz-paths``,
``ej-ritz-paths-poly2``; :func:`~.oracle.fit_over_paths`), the per-path oracle (``oracle``),
constant blends alpha J^E# +
(1 - alpha) J^DC# (``blend-<alpha>``, :mod:`~.blend`), and every path agent found
(:mod:`~.generalize`), per seed and as groups with mean and 95 % t-interval over seeds.
Results are written (atomically, at the end) to ``heldout.json`` and ``heldout.md``; the
per-path results are kept there under a key of everything they depend on
(:func:`unit_key`), so a rerun with new agents computes only the new units.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from ...fitting import AugmentingMap
from ...fitting.files import output_folder, write_atomic
from ...robots import make_robot, positive_int
from ..executors import make_executor
from ..leaderboard import pareto_fronts
from ..methods import BASELINES
from ..scenarios import rollout
from .blend import blend_kwargs
from .generalize import FIT_TOL, RESIDUAL_SCALE, PathAgent, discover, load_policy
from .oracle import ConstantPolicy, fit_over_paths, oracle_residual
from .path_env import make_path_env
from .paths import ClosedPath, PathSampler, follow, load_paths, save_paths, test_set

CYCLES = 3
TEST_PATHS = 64
#: most test paths and cycles one run may ask for (a 3R path-cycle is ~0.1 s per method)
MAX_TEST_PATHS, MAX_CYCLES = 4096, 100
#: the robots with a closed-path distribution (the paper's region, :mod:`~.paths`)
ROBOTS = ("planar3r", "puma560")
#: seed and size of the training-distribution sample the ``ej-ritz-paths`` maps are fitted on
FIT_SEED, FIT_PATHS = 1, 256
#: the agent kinds that choose one residual per path (and so can be guarded, :func:`guarded`)
EPISODE_BASES = ("linear", "polynomial")
#: constant blends alpha J^E# + (1 - alpha) J^DC# scored beside the others
BLENDS = (0.25, 0.5, 0.75)
COLUMNS = ("method", "seeds", "heldout_leakage", "leakage_median", "heldout_drift_K",
           "oracle_fraction", "unclosed", "fell_back", "failures", "pareto", "train_decisions",
           "train_seconds")
#: a path whose joint path ends further than this from q(0) after K cycles is ``unclosed``
UNCLOSED = 1e-3


@dataclass(frozen=True)
class HeldoutMethod:
    """One method on the held-out set; ``kind``: zero residual, per-path oracle, or agent."""

    name: str
    inverse: str = "ej"
    ritz: dict | None = None  #: AugmentingMap.to_dict() of an "ej" method
    kind: str = "zero"
    agent: PathAgent | None = None
    alpha: float | None = None  #: kind "blend": alpha J^E# + (1 - alpha) J^DC#, constant
    #: an episode-mode agent whose residual is checked on the observed path first (:func:`guarded`)
    guard: bool = False

    @property
    def group(self) -> str | None:
        """The agent group the method's row is aggregated in (None: no agent)."""
        if self.agent is None:
            return None
        return self.agent.group + ("+guard" if self.guard else "")


def baselines(robot: str) -> tuple[list[HeldoutMethod], dict]:
    """The untrained methods (every leaderboard baseline, :data:`~..methods.BASELINES`, then
    the ones of this benchmark) and what the distribution fits were fitted on."""
    r = make_robot(robot)
    maps = {m.name: m.ritz_map(r, FIT_TOL) for m in BASELINES.values()}
    methods = [HeldoutMethod(m.name, m.inverse, None if mp is None else mp.to_dict())
               for m, mp in zip(BASELINES.values(), maps.values(), strict=True)]
    linear, poly = maps["ej-ritz"], maps["ej-ritz-poly2"]  # = base_map(robot, basis)
    assert linear is not None and poly is not None  # both are "ej" methods with a basis
    sampler = PathSampler(r, linear)
    train = sampler.sample(np.random.default_rng(FIT_SEED), FIT_PATHS)
    region = sampler.region
    assert region is not None  # __post_init__ set it
    on_paths, info = fit_over_paths(r, train, linear, region, "linear")
    on_paths2, info2 = fit_over_paths(r, train, poly, region, "polynomial", 2)
    methods += [HeldoutMethod("ej-ritz-paths", ritz=on_paths.to_dict()),
                HeldoutMethod("ej-ritz-paths-poly2", ritz=on_paths2.to_dict()),
                HeldoutMethod("oracle", ritz=linear.to_dict(), kind="oracle"),
                *(HeldoutMethod(f"blend-{al:g}", ritz=linear.to_dict(), kind="blend", alpha=al)
                  for al in BLENDS)]
    return methods, {"ej-ritz-paths": {**info, "c": on_paths.coefficients.ravel().tolist()},
                     "ej-ritz-paths-poly2": info2, "seed": FIT_SEED}


def agent_methods(agents_dir, robot: str) -> list[HeldoutMethod]:
    """Every path agent, and each episode-mode agent once more with :func:`guarded`."""
    out = []
    for a in discover(agents_dir, robot):
        out.append(HeldoutMethod(a.name, ritz=a.card["ritz_map"], kind="agent", agent=a))
        if a.card["basis"] in EPISODE_BASES:
            name = a.name.replace(a.group, a.group + "+guard")
            out.append(HeldoutMethod(name, ritz=a.card["ritz_map"], kind="agent", agent=a,
                                     guard=True))
    return out


def guarded(env, policy, ritz: AugmentingMap, path: ClosedPath):
    """The guard of an episode-mode agent, decided before the run from what it observes:
    if the extended Jacobian of its chosen residual cannot follow the path (the check every
    path passed for the Ritz map: :func:`~.paths.follow`, clear of extended singularities and
    inside the fitted box), run the zero residual (the Ritz map) instead. Returns (policy,
    whether it fell back)."""
    obs, _ = env.reset(seed=0)
    action = np.clip(policy.predict(obs, deterministic=True)[0], -1.0, 1.0)
    inner = env.unwrapped
    chosen = AugmentingMap(ritz.basis, inner.inverse.coefficients(action))
    if follow(inner.robot, chosen, [path], inner.sampler.region).ok[0]:
        return policy, False
    return ConstantPolicy(np.zeros(env.action_space.shape)), True


class AgentPathPolicy:
    def __init__(self, model):
        self.model = model

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self.model.predict(observation, deterministic=deterministic)


def score_unit(robot: str, method: HeldoutMethod, path: dict, cycles: int) -> dict:
    """One (method, test path) unit: leakage, drift and what happened. Picklable."""
    p = ClosedPath.from_dict(path)
    ritz = AugmentingMap.from_dict(method.ritz) if method.ritz else None
    scale = method.agent.card["residual_scale"] if method.agent else RESIDUAL_SCALE
    basis = method.agent.card["basis"] if method.agent else None
    blended = method.kind == "blend" or basis == "blend"
    kind = (blend_kwargs() if blended else
            {"inverse": method.inverse,
             "residual_mode": "step" if basis == "step" else "episode"})
    env = make_path_env(robot, path=p, ritz_map=ritz, cycles=cycles, residual_scale=scale,
                        **kind)
    action, fell_back = None, None
    policy: ConstantPolicy | AgentPathPolicy
    if method.kind == "blend":
        assert method.alpha is not None  # every "blend" method has its alpha
        policy = ConstantPolicy([2 * method.alpha - 1])
    elif method.kind == "oracle":
        assert ritz is not None  # the oracle starts from the linear Ritz map
        action = oracle_residual(robot, ritz, p, scale)[0]
        policy = ConstantPolicy(action)
    elif method.kind == "agent":
        assert method.agent is not None  # agent_methods sets it
        policy = AgentPathPolicy(load_policy(method.agent.folder, method.agent.card_text))
        if method.guard:
            assert ritz is not None  # an agent carries its Ritz map
            policy, fell_back = guarded(env, policy, ritz, p)
    else:
        policy = ConstantPolicy(np.zeros(env.action_space.shape))
    t0 = time.perf_counter()
    trace = rollout(env, policy)
    return {"leakage": float(np.mean(trace.leakage[1:])),
            "drift_K": float(np.linalg.norm(trace.q[-1] - trace.q[0])),
            "cycles": int(trace.closures.size), "singular": trace.singular,
            "action": None if action is None else np.asarray(action).tolist(),
            **({} if fell_back is None else {"fell_back": fell_back}),
            "seconds": time.perf_counter() - t0}


def unit_key(method: HeldoutMethod, test_digest: str, cycles: int) -> str:
    """What a (method, path) result depends on: the method's definition (its map, blend,
    agent weights), the test set's bytes and the cycles; results are reused under this key."""
    spec = {"name": method.name, "inverse": method.inverse, "ritz": method.ritz,
            "kind": method.kind, "alpha": method.alpha, "scale": RESIDUAL_SCALE,
            "agent": method.agent.card.get("weights_sha256") if method.agent else None,
            "test": test_digest, "cycles": cycles}
    if method.guard:  # (absent otherwise: the keys of the other methods stay as they were)
        spec["guard"] = True
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]


def interval(values) -> tuple[float, float | None]:
    """Mean and the half-width of its 95 % Student-t interval (None for one value)."""
    v = np.asarray(values, dtype=float)
    if v.size < 2:
        return float(v.mean()), None
    return float(v.mean()), float(stats.t.ppf(0.975, v.size - 1) * stats.sem(v))


def oracle_fraction(leakage: float, ritz: float, oracle: float) -> float | None:
    """(L_ritz - L) / (L_ritz - L_oracle); None when the oracle gains nothing."""
    gain = ritz - oracle
    return None if not gain > 0 else (ritz - leakage) / gain


def summarise(per_path: dict[str, list[dict]], methods: list[HeldoutMethod]) -> list[dict]:
    """One row per method, then one per agent group (mean ± 95 % CI over its seeds)."""
    def mean(name, key):
        return float(np.mean([u[key] for u in per_path[name]]))

    ritz, oracle = mean("ej-ritz", "leakage"), mean("oracle", "leakage")
    rows = []
    for m in methods:
        L = mean(m.name, "leakage")
        row = {"method": m.name, "seeds": 1 if m.agent else None, "heldout_leakage": L,
               "leakage_median": float(np.median([u["leakage"] for u in per_path[m.name]])),
               "heldout_drift_K": mean(m.name, "drift_K"),
               "oracle_fraction": oracle_fraction(L, ritz, oracle),
               "unclosed": sum(1 for u in per_path[m.name] if u["drift_K"] > UNCLOSED),
               "failures": sum(1 for u in per_path[m.name] if u["singular"])}
        if m.agent:
            card = m.agent.card
            if m.guard:
                row["fell_back"] = sum(bool(u.get("fell_back")) for u in per_path[m.name])
            row.update(group=m.group, train_decisions=card["decisions"],
                       train_seconds=card["wall_time_s"])
        rows.append(row)
    groups: dict[str, list[dict]] = {}
    for row in rows:
        if row.get("group"):
            groups.setdefault(row["group"], []).append(row)
    for name, members in groups.items():
        agg = {"method": name, "seeds": len(members), "group_of": [r["method"] for r in members],
               "unclosed": sum(r["unclosed"] for r in members),
               "failures": sum(r["failures"] for r in members)}
        if "fell_back" in members[0]:
            agg["fell_back"] = sum(r["fell_back"] for r in members)
        for key in ("heldout_leakage", "leakage_median", "heldout_drift_K", "oracle_fraction",
                    "train_decisions", "train_seconds"):
            vals = [r[key] for r in members if r[key] is not None]
            agg[key], agg[key + "_ci95"] = interval(vals) if vals else (None, None)
        rows.append(agg)
    singles = [r for r in rows if r.get("seeds") in (None, 1)]
    for r in singles:
        r["robot"] = "-"
    for r, front in zip(singles, pareto_fronts(singles, ("heldout_leakage", "heldout_drift_K")),
                        strict=True):
        r["pareto"] = "*" if front == 1 else ""
        del r["robot"]
    return rows


def _fmt(value, ci=None) -> str:
    if value is None:
        return "-"
    text = f"{value:.3g}" if isinstance(value, float) else str(value)
    return text if ci is None else f"{text} ± {ci:.2g}"


def markdown(robot: str, rows: list[dict], meta: dict) -> str:
    lines = [f"## {robot}: {meta['paths']} held-out paths, {meta['cycles']} cycles each", "",
             "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(c), r.get(c + "_ci95")) for c in COLUMNS)
                     + " |")
    return "\n".join(lines) + "\n"


def test_set_for(out: Path, robot: str, count: int, given=None) -> tuple[list[ClosedPath], Path]:
    """The held-out paths: ``given`` (a file), or ``<out>/heldout_paths_<robot>.json`` (created
    on first use)."""
    path = Path(given) if given else out / f"heldout_paths_{robot}.json"
    if path.exists():
        paths = load_paths(path, robot)
        if not given and len(paths) != count:
            raise ValueError(f"{path} holds {len(paths)} paths, not {count}; ask for "
                             f"{len(paths)} paths (--paths, --heldout) or delete it")
        return paths, path
    if given:
        raise ValueError(f"no test set at {str(path)!r}")
    paths = test_set(robot, count)
    save_paths(path, robot, paths)
    return paths, path


def heldout(robot: str = "planar3r", agents_dir="results/paths", out="results",
            count: int = TEST_PATHS, cycles: int = CYCLES, executor: str = "local",
            workers: int | None = None, address: str | None = None, test_file=None,
            methods: list[str] | None = None, progress: bool = True) -> tuple[list[dict], dict]:
    """Score every method on the held-out paths; writes heldout.{json,md} to ``out``."""
    out = output_folder(out)
    rows, meta, results = score(robot, agents_dir, out, count, cycles, executor, workers,
                                address, test_file, methods, progress)
    for name, text in files(results).items():
        write_atomic(out / name, text)
    return rows, meta


def read_results(out: Path) -> dict:
    """What ``<out>/heldout.json`` holds ({} before the first run)."""
    result_file = Path(out) / "heldout.json"
    try:
        return json.loads(result_file.read_text()) if result_file.exists() else {}
    except json.JSONDecodeError as err:
        raise ValueError(f"{result_file} is not valid JSON ({err}); move it away") from None


def files(results: dict) -> dict[str, str]:
    """heldout.json and heldout.md of ``results`` ({robot: rows, meta, per-path, cache})."""
    return {"heldout.json": json.dumps(results, indent=1) + "\n",
            "heldout.md": "\n".join(markdown(r, v["rows"], v["meta"])
                                     for r, v in results.items())}


def score(robot: str, agents_dir, out: Path, count: int = TEST_PATHS, cycles: int = CYCLES,
          executor: str = "local", workers: int | None = None, address: str | None = None,
          test_file=None, methods: list[str] | None = None, progress: bool = True,
          results: dict | None = None) -> tuple[list[dict], dict, dict]:
    """:func:`heldout` without writing the results: (rows, meta, results), ``results`` (default
    :func:`read_results` of ``out``) updated with this robot's (the test set itself is written
    on first use)."""
    from concurrent.futures import as_completed

    from tqdm.auto import tqdm

    if robot not in ROBOTS:
        raise ValueError(f"held-out paths exist for {', '.join(ROBOTS)}, not {robot!r}")
    count = positive_int(count, "paths", maximum=MAX_TEST_PATHS)
    cycles = positive_int(cycles, "cycles", maximum=MAX_CYCLES)
    paths, file = test_set_for(out, robot, count, test_file)
    chosen, fits = baselines(robot)
    chosen += agent_methods(agents_dir, robot)
    if methods:
        keep = {"ej-ritz", "oracle", *methods}
        chosen = [m for m in chosen if m.name in keep or m.group in keep]
    t0 = time.perf_counter()
    previous = read_results(out) if results is None else results
    digest = hashlib.sha256(Path(file).read_bytes()).hexdigest()
    cache = previous.get(robot, {}).get("cache", {})
    keys = {m.name: unit_key(m, digest, cycles) for m in chosen}
    per_path: dict[str, list] = {m.name: list(cache.get(keys[m.name], [None] * len(paths)))
                                 for m in chosen}
    units = [(m, i) for m in chosen for i in range(len(paths)) if per_path[m.name][i] is None]
    reused = len(chosen) * len(paths) - len(units)
    with make_executor(executor, workers, address) as runner:
        futures = {runner.submit(score_unit, robot, m, paths[i].to_dict(), cycles): (m.name, i)
                   for m, i in units}
        for fut in tqdm(as_completed(futures), total=len(futures),
                        desc=f"ikgym heldout {robot}", disable=not progress):
            name, i = futures[fut]
            per_path[name][i] = fut.result()
        workers = runner.workers
    rows = summarise(per_path, chosen)
    seconds = {m.name: round(sum(u["seconds"] for u in per_path[m.name]), 2) for m in chosen}
    meta = {"robot": robot, "paths": len(paths), "cycles": cycles, "test_set": str(file),
            "test_set_sha256": digest, "units_computed": len(units), "units_reused": reused,
            "families": {f: sum(p.family == f for p in paths) for f in ("triangle", "ellipse")},
            "residual_scale": RESIDUAL_SCALE, "fit_tol": FIT_TOL, "distribution_fits": fits,
            "executor": executor, "workers": workers,
            "seconds": round(time.perf_counter() - t0, 2), "rollout_seconds": seconds}
    cache.update({keys[m.name]: per_path[m.name] for m in chosen})
    previous[robot] = {"meta": meta, "rows": rows, "per_path": per_path, "cache": cache}
    return rows, meta, previous
