"""One method's results on one suite and robot: the per-run units, the summary row, provenance.

:func:`evaluate` scores a protocol method (:class:`~.method.IKMethod`) on a suite
(:mod:`.suites`); :class:`Results` is what it returns, saved as JSON (schema
:data:`SCHEMA`) and read back as untrusted data (size-bounded, strict JSON, every field checked).

The summary leads with what is robust. For ``paper-*`` suites it is the leaderboard row (one run
per scenario). For ``heldout-*`` it is, per test set, the primary endpoints: the failure rate (a
path not closed after K cycles, ``|q(T) - q(0)| > 1e-3``, or stopped singular, diverged or by the
method) and the median leakage over the paths; then the secondary mean leakage over the paths
that closed. For the median a run that stopped (singular, diverged, or by the method) counts at
+inf (it never makes a method look better); a run that completed without closing keeps its
leakage.
"""

from __future__ import annotations

import json
import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

from ...fitting.files import parse_json, read_bounded, write_atomic
from ...robots.validation import choice, json_number, positive_int, printable
from ..provenance import provenance
from .compare import compare
from .endpoints import path_summary
from .method import check_method
from .runner import TIME_LIMIT, run_method, run_path
from .suites import Suite, get_suite

SCHEMA = "ikgym.results/1"
#: a results file is read only up to this size
MAX_BYTES = 1 << 24
#: the numeric fields of a held-out unit, each a JSON number or null
UNIT_NUMBERS = ("leakage", "drift_K", "closure_1", "seconds")


def results_name(method: str, suite: str, robot: str) -> str:
    """The file name of a method's results: ``<method>.<suite>.<robot>.json`` (characters
    other than letters, digits, ``+``, ``-`` and ``_`` in the name as ``_``)."""
    safe = re.sub(r"[^A-Za-z0-9+_-]", "_", method)
    return f"{safe}.{suite}.{robot}.json"


@dataclass(frozen=True)
class Results:
    """``units``: {scenario: figures} (paper suites) or {test set: [unit per path]} (held-out);
    ``summary``: the row; ``meta``: the suite's definition, ikgym's version and commit, the
    machine, the wall time and the time limit."""

    method: str
    suite: str
    robot: str
    units: dict
    summary: dict
    meta: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"schema": SCHEMA, "method": self.method, "suite": self.suite,
                "robot": self.robot, "summary": self.summary, "units": self.units,
                "meta": self.meta}

    def to_json(self) -> str:
        return json.dumps(_finite(self.to_dict()), indent=1, allow_nan=False) + "\n"

    def save(self, path) -> Path:
        """Write the results as JSON (atomically: a crash leaves an earlier file whole)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        return write_atomic(path, self.to_json())

    @classmethod
    def load(cls, path) -> Results:
        """A results file read as data (bounded, strict JSON, fields checked); ValueError
        naming the file and the field otherwise."""
        what = f"results file {printable(path)}"
        data = parse_json(read_bounded(Path(path), MAX_BYTES, what), what)
        if not isinstance(data, dict) or data.get("schema") != SCHEMA:
            raise ValueError(f"{what} is not an ikgym results file of schema {SCHEMA!r}")
        for key, kind in (("method", str), ("suite", str), ("robot", str), ("summary", dict),
                          ("units", dict), ("meta", dict)):
            if not isinstance(data.get(key), kind):
                raise ValueError(f"{what}: {key!r} must be a JSON {kind.__name__}")
        try:
            suite = get_suite(data["suite"])
            choice(data["robot"], "robot", suite.robots)
        except ValueError as err:
            raise ValueError(f"{what}: {err}") from None
        if suite.kind == "paths":
            check_path_units(data["units"], suite, what)
        else:
            check_figures(data["units"], what)
        return cls(data["method"], data["suite"], data["robot"], data["units"],
                   data["summary"], data["meta"])

    def compare(self, published=None, plot=None):
        """This row beside every published row of its suite and robot (:func:`.compare`)."""
        return compare(self, published, plot)


def check_figures(units: dict, what: str) -> None:
    for scenario, figures in units.items():
        if not isinstance(figures, dict) or len(figures) > 64:
            raise ValueError(f"{what}: units[{printable(scenario, 40)}] must be a dict of figures")
        for k, v in figures.items():
            if not (v is None or isinstance(v, (bool, str)) and len(str(v)) <= 2000
                    or json_number(v)):
                raise ValueError(f"{what}: {printable(scenario, 40)}.{printable(k, 40)} is "
                                 f"not a figure")


def check_path_units(units: dict, suite: Suite, what: str) -> None:
    names = {s.name: s.count for s in suite.sets}
    for name, rows in units.items():
        if name not in names or not isinstance(rows, list) or not 0 < len(rows) <= names[name]:
            raise ValueError(f"{what}: units[{printable(name, 40)}] must be a list of 1 to "
                             f"the set's paths, for the sets {', '.join(names)}")
        for i, u in enumerate(rows):
            ok = isinstance(u, dict) and all(u.get(k) is None or json_number(u[k], 0)
                                             for k in UNIT_NUMBERS) \
                and isinstance(u.get("singular"), bool) \
                and (u.get("failed") is None or isinstance(u["failed"], str))
            if not ok:
                raise ValueError(f"{what}: units[{name!r}][{i}] is not a held-out unit")


def evaluate(method, suite: str = "paper-v1", robot: str = "planar3r", *,
             paths: int | None = None, time_limit: float = TIME_LIMIT,
             progress: bool = False) -> Results:
    """Score ``method`` (a protocol method) on ``suite`` for ``robot``: :class:`Results`.

    ``paths``: a held-out suite's first that many paths of each set (default all; a quick look,
    recorded in the results and kept by :func:`.compare`, which pairs the same paths).
    ``time_limit``: seconds per run, past which the run is a failure with that reason."""
    check_method(method)
    s = get_suite(suite)
    choice(robot, "robot", s.robots)
    t0 = time.perf_counter()
    units: dict = {}
    if s.kind == "scenarios":
        for scenario in s.scenarios(robot):
            units[scenario], _ = run_method(method, scenario, robot, s.quick, s.cycles,
                                            time_limit)
        summary = {k: v for figures in units.values() for k, v in figures.items()}
    else:
        count = None if paths is None else positive_int(paths, "paths", maximum=4096)
        from tqdm.auto import tqdm

        for test_set in s.sets:
            chosen = test_set.paths(robot)[:count]
            units[test_set.name] = [run_path(method, robot, p, s.cycles, time_limit)
                                    for p in tqdm(chosen, desc=f"{method.name} {test_set.name}",
                                                  disable=not progress)]
        summary = {name: path_summary(rows) for name, rows in units.items()}
    meta = {"suite": s.to_dict(), "paths": paths, "time_limit_s": time_limit,
            **provenance(f"evaluate({method.name!r}, {suite!r}, {robot!r})",
                         time.perf_counter() - t0)}
    return Results(method.name, s.id, robot, _finite(units), summary, meta)


def _finite(value):
    """Non-finite floats as None (strict JSON); the failure fields say why."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value
