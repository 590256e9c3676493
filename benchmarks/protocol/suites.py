"""Suites: named, versioned task sets a paper can cite ("heldout-v1, 64 paths").

A suite is data (its scenarios' parameters, or its test sets with the sha256 of each file) and
the version of the scoring code that turns runs into figures. Changing either makes a new
version; the old ones stay defined here and runnable. Every result file names its suite's id
(``<name>-v<version>``) and scoring version, and :func:`~.compare.compare` refuses results of
different suites.

``paper-v1``
    the paper's experiments per robot (:mod:`ikgym.benchmarks.scenarios`): the IK run, K = 10
    closed cycles and the 10 s hold (also on pymunk for the 3R), Ritz fits at tol 1e-4;
``paper-quick-v1``
    the same at the bench's ``--quick`` budget (K = 2, a 2 s hold, tol 1e-3): a smoke test,
    not a result;
``heldout-v1``
    the held-out study's closed paths (:mod:`ikgym.benchmarks.rl.heldout`): 64 paths per set
    (``model``: the training distribution; ``shifted``: wider, with the figure-eight) per robot,
    followed for K = 3 cycles of 6 s; the sets are drawn again from their seeds and checked
    against the published files' sha256 (so a numpy that draws differently is refused, not
    scored).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field

import numpy as np

from ...robots import make_robot
from ...robots.validation import printable
from ..paths.batch import fitting_box
from ..paths.closed import FAMILIES, SCHEMA, TEST_SEED, TRAIN_FAMILIES, ClosedPath, PathSampler
from ..scenarios import scenarios_for

#: the version of the scoring code (figures from runs); a change here makes new suite versions
SCORING = "ikgym.scoring/1"


@dataclass(frozen=True)
class PathSet:
    """One held-out test set: drawn with ``seed`` at ``spread`` from ``families``; ``sha256``
    per robot of its file as :func:`ikgym.benchmarks.paths.closed.save_paths` writes it."""

    name: str
    seed: int
    spread: float
    families: tuple
    count: int
    sha256: dict

    def paths(self, robot: str) -> list[ClosedPath]:
        """The set's paths for ``robot``, drawn again and checked against the sha256."""
        if robot not in self.sha256:
            raise ValueError(f"test set {self.name!r} has no paths for {robot!r}; it has "
                             f"{', '.join(self.sha256)}")
        sampler = PathSampler(make_robot(robot), region=fitting_box(robot),
                              spread=self.spread, families=self.families)
        paths = sampler.sample(np.random.default_rng(self.seed), self.count)
        data = {"schema": SCHEMA, "robot": robot, "seed": self.seed,
                "paths": [p.to_dict() for p in paths]}
        digest = hashlib.sha256((json.dumps(data, indent=1) + "\n").encode()).hexdigest()
        if digest != self.sha256[robot]:
            raise ValueError(f"test set {self.name!r} of {robot!r} drawn here has sha256 "
                             f"{digest[:12]}..., not the published {self.sha256[robot][:12]}...;"
                             f" this numpy or scipy draws the paths differently: install the "
                             f"locked versions (constraints/ci.txt)")
        return paths


@dataclass(frozen=True)
class Suite:
    """A named, versioned task set (see the module docstring); ``kind`` "scenarios" or
    "paths"."""

    name: str
    version: int
    kind: str
    robots: tuple
    description: str
    cycles: int
    quick: bool = False
    sets: tuple = ()
    period: float = 6.0
    scoring: str = SCORING
    extra: dict = field(default_factory=dict)

    @property
    def id(self) -> str:
        return f"{self.name}-v{self.version}"

    def scenarios(self, robot: str) -> tuple[str, ...]:
        return scenarios_for(robot) if self.kind == "scenarios" else ("path",)

    def to_dict(self) -> dict:
        out = {"id": self.id, "name": self.name, "version": self.version, "kind": self.kind,
               "robots": list(self.robots), "cycles": self.cycles, "quick": self.quick,
               "scoring": self.scoring}
        if self.kind == "paths":
            out["period"] = self.period
            out["sets"] = {s.name: {"seed": s.seed, "spread": s.spread, "count": s.count,
                                    "families": list(s.families), "sha256": s.sha256}
                           for s in self.sets}
        return out


HELDOUT_SETS = (
    PathSet("model", TEST_SEED, 0.6, TRAIN_FAMILIES, 64, {
        "planar3r": "87b71eaaac7af09eaf0ab090ea298cb135811016e310bc46acc78fcbdf824040",
        "puma560": "c4f9412af2a9e0e0777fad623079586fcc54684c488f7a6f5c5727497bab783b"}),
    PathSet("shifted", TEST_SEED + 1, 0.9, FAMILIES, 64, {
        "planar3r": "a4fb3ddd977097d9d7c8848810a9cee73cd05584bfee3e9a03bdd74fde8ff2a1",
        "puma560": "75be87fdb1c5e932dbc0c7e59a99a566b0aa34332b15648219289860efac247c"}),
)

SUITES = {s.id: s for s in (
    Suite("paper", 1, "scenarios", ("planar3r", "puma560", "panda"),
          "the paper's IK run, K = 10 closed cycles and the 10 s hold", cycles=10),
    Suite("paper-quick", 1, "scenarios", ("planar3r", "puma560", "panda"),
          "paper-v1 at the --quick budget (a smoke test)", cycles=2, quick=True),
    Suite("heldout", 1, "paths", ("planar3r", "puma560"),
          "64 held-out closed paths per set (model, shifted), K = 3 cycles of 6 s", cycles=3,
          sets=HELDOUT_SETS),
)}


def get_suite(name: str) -> Suite:
    """The suite of id ``name`` (e.g. "paper-v1"), or a ValueError listing them."""
    if not isinstance(name, str) or name not in SUITES:
        raise ValueError(f"unknown suite {printable(name)}; choose one of {', '.join(SUITES)}")
    return SUITES[name]
