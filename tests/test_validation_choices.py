"""The held-out study's tuned choices are the validation study's: the guard margin and the
best amortised model of each robot (``docs/results/validation.json``), made by the rules of
:mod:`ikgym.benchmarks.studies.validation` on validation paths that regenerate from their
seed."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from ikgym.benchmarks.rl import heldout as H
from ikgym.benchmarks.studies import validation as V

PUBLISHED = Path(__file__).resolve().parents[1] / "docs" / "results" / "validation.json"


@pytest.fixture(scope="module")
def published() -> dict:
    return json.loads(PUBLISHED.read_text())


@pytest.mark.parametrize("robot", H.ROBOTS)
def test_the_scoring_uses_the_choices_made_on_validation_paths(published, robot):
    found = published[robot]
    assert H.GUARD_MARGIN[robot] == found["margin"] == V.choose_margin(found["margins"])
    assert H.BEST_AMORTIZED[robot] == found["best_amortized"] == V.best_amortized(found["rows"])
    assert published["fallbacks"] == list(H.FALLBACKS) and found["seed"] not in {
        s[0] for s in H.TEST_SETS.values()}


def test_the_validation_paths_regenerate_from_their_seed(published, tmp_path):
    found = published["planar3r"]
    file = V.validation_paths("planar3r", found["paths"], tmp_path)
    assert hashlib.sha256(file.read_bytes()).hexdigest() == found["paths_sha256"]


def test_the_margin_rule_takes_fewest_failures_then_lowest_median_then_smallest():
    table = [{"margin": 0.0, "failures": 3, "leakage_median": 1.0},
             {"margin": 0.01, "failures": 1, "leakage_median": 2.0},
             {"margin": 0.02, "failures": 1, "leakage_median": 2.0},
             {"margin": 0.05, "failures": 1, "leakage_median": 1.5}]
    assert V.choose_margin(table) == 0.05
    assert V.choose_margin(table[:3]) == 0.01


def test_the_best_amortised_model_is_a_guarded_one_by_failures_then_median():
    rows = [{"method": "amortized-knn", "failure_rate": 0.0, "leakage_median": 0.1},
            {"method": "amortized-knn+guard", "failure_rate": 0.0, "leakage_median": 2.0},
            {"method": "amortized-ridge+guard", "failure_rate": 0.0, "leakage_median": 1.0},
            {"method": "amortized-mlp+guard", "failure_rate": 0.1, "leakage_median": 0.5},
            {"method": "planner+guard", "failure_rate": 0.0, "leakage_median": 0.01}]
    assert V.best_amortized(rows) == "amortized-ridge+guard"


def test_the_margin_table_counts_the_guarded_failures_of_the_methods_it_decides_for():
    def unit(L, closure=1e-9, margin=0.5, drift=0.0):
        return {"leakage": L, "drift_K": drift, "closure_1": closure, "margin": margin,
                "singular": False, "leaves_box": False, "z": None}

    per_path = {"ej-ritz": [unit(1.0, margin=0.03), unit(1.0, closure=1.0)],
                "pinv": [unit(5.0, margin=None), unit(5.0, margin=None, closure=1.0)],
                # closes its rehearsal at a small margin, then drifts: the margin would refuse it
                "planner": [unit(0.1, margin=0.01, drift=0.1), unit(0.1)]}
    rows = [{"method": m} for m in per_path]
    table = {r["margin"]: r for r in V.margin_table({"paths": 2, "per_path": per_path,
                                                    "rows": rows}, (0.0, 0.02, 0.05))}
    assert all(r["methods"] == 1 for r in table.values())  # the planner; not the fallbacks
    assert table[0.0]["failures"] == 1  # its own drifting run
    assert table[0.02]["failures"] == 0  # refused: ej-ritz runs instead
    assert table[0.05]["failures"] == 0  # pinv runs, and leaks more
    assert table[0.05]["leakage_median"] > table[0.02]["leakage_median"]
    assert V.choose_margin(list(table.values())) == 0.02
