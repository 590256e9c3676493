"""The held-out planner is reproducible: a rerun gives the published units, the restarts and
their spread are part of each unit, and the cache keys follow the planner's definition."""

import json
from pathlib import Path

import numpy as np
import pytest

from ikgym.benchmarks.paths import planner as P
from ikgym.benchmarks.paths.closed import load_paths
from ikgym.benchmarks.rl import heldout as H

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
#: 3R model-set paths: 19, whose published unit once depended on the rounding of L-BFGS-B's
#: iterates (a competing optimum, 7.31 against 1.67, reached from the same starts), and two
#: paths of a single clear optimum
PATHS = (19, 3, 17)


@pytest.fixture(scope="module")
def published() -> dict:
    return json.loads((RESULTS / "heldout.json").read_text())


@pytest.fixture(scope="module")
def planar3r():
    return H.planner_method("planar3r"), load_paths(RESULTS / "heldout_paths_planar3r.json",
                                                    "planar3r")


@pytest.mark.regression
@pytest.mark.parametrize("index", PATHS)
def test_rerunning_the_planner_gives_the_published_unit(published, planar3r, index):
    """As ``ikgym heldout`` scores it (:func:`score_rows`, one path a job): the 3-cycle leakage,
    the chosen z and the best of the restarts to 1e-6 relative."""
    method, paths = planar3r
    unit = H.score_rows("planar3r", method, [paths[index].to_dict()], H.CYCLES, [index])[0]
    mine = published["planar3r"]["sets"]["model"]["per_path"]["planner"][index]
    assert unit["leakage"] == pytest.approx(mine["leakage"], rel=1e-6)
    np.testing.assert_allclose(unit["z"], mine["z"], rtol=0, atol=1e-6)
    assert unit["spread"]["best"] == pytest.approx(mine["spread"]["best"], rel=1e-6)
    assert unit["spread"]["at_best"] == mine["spread"]["at_best"] >= 2
    assert len(unit["restarts"]) == len(mine["restarts"]) == P.STARTS


def test_the_published_planner_rows_are_of_this_planner(published):
    """Every robot's planner units and labels were computed by the planner of today's
    definition (its budget, recorded in the file), each with its restarts and their spread."""
    for robot in H.ROBOTS:
        data = published[robot]
        assert data["meta"]["planner"] == P.budget()
        for s in data["sets"].values():
            for u in s["per_path"]["planner"]:
                assert u["planner"] == P.PLANNER and H.check_unit(u)
                assert u["spread"]["of"] == "env" and u["spread"]["starts"] == len(u["restarts"])
        for u in data["labels"]["units"]:
            assert u["planner"] == P.PLANNER and u["spread"]["of"] == "surrogate"


def test_the_cache_key_changes_with_the_planner(monkeypatch, planar3r):
    """A cached plan of another planner version or budget is never served; the other methods'
    keys do not depend on the planner."""
    method, paths = planar3r
    path = paths[0].to_dict()
    fixed = H.HeldoutMethod("pinv", inverse="pinv")

    def keys():
        return (H.unit_key("unit", "planar3r", method.spec(), path, 3),
                H.unit_key("label", "planar3r", method.spec(), path, 1),
                H.unit_key("unit", "planar3r", fixed.spec(), path, 3))

    unit, label, other = keys()
    monkeypatch.setattr(P, "PLANNER", "ikgym.planner/next")
    assert keys()[0] != unit and keys()[1] != label and keys()[2] == other
    monkeypatch.undo()
    assert keys() == (unit, label, other)
    monkeypatch.setattr(P, "STARTS", P.STARTS + 1)  # a budget change alone changes them too
    assert keys()[0] != unit and keys()[1] != label and keys()[2] == other


def test_the_spread_counts_the_starts_that_reach_the_best():
    s = P.spread([2.0, 1.0, 1.0 + 5e-7, np.inf, 3.0])
    assert s == {"starts": 5, "best": 1.0, "median": pytest.approx(1.5), "worst": 3.0,
                 "at_best": 2, "infeasible": 1}
    assert P.spread([np.inf, np.inf])["best"] is None


@pytest.mark.parametrize("change", [
    {"restarts": [{"start": [0.0], "z": [0.0], "surrogate": float("nan"), "env": 1.0,
                   "iterations": 3}]},
    {"restarts": [{"start": [0.0], "z": "x", "surrogate": 1.0, "env": 1.0, "iterations": 3}]},
    {"restarts": [{"start": [0.0], "z": [0.0], "surrogate": 1.0, "env": 1.0,
                   "iterations": True}]},
    {"restarts": {"z": [0.0]}},
    {"spread": {"of": "env", "starts": 8, "best": -1.0, "median": 1.0, "worst": 1.0,
                "at_best": 1, "infeasible": 0}},
    {"spread": {"of": "oracle", "starts": 8, "best": 1.0, "median": 1.0, "worst": 1.0,
                "at_best": 1, "infeasible": 0}},
])
def test_a_cached_unit_with_malformed_restarts_is_not_trusted(change):
    unit = {"key": "k", "leakage": 1.0, "drift_K": 0.0, "cycles": 3, "closure_1": 1e-9,
            "singular": False, "margin": 0.3, "leaves_box": False, "z": [0.1, 0.2],
            "seconds": 1.0}
    assert H.check_unit(unit)
    assert not H.check_unit({**unit, **change})
