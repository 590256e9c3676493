"""The README's held-out answer: its figures are the files' and its rankings hold in them."""

import copy
import json
from pathlib import Path

from ikgym.benchmarks.answer import amortized_sentence, answer, planner_sentence
from ikgym.benchmarks.leaderboard import fmt

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def _load(name):
    return json.loads((RESULTS / name).read_text())


def test_the_answer_quotes_the_files_rows():
    held = _load("heldout.json")
    text = answer(held, _load("rl-budget.json"), _load("heldout-mismatch.json"),
                  _load("rl-budget-mismatch.json"))
    for robot in ("planar3r", "puma560", "panda"):
        rows = {r["method"]: r for r in held[robot]["sets"]["model"]["rows"]}
        assert fmt(rows["planner"]["leakage_median"]) in text
        assert fmt(rows["ej-ritz"]["leakage_median"]) in text
    assert "{" not in text and "None" not in text


def test_a_ranking_is_said_only_where_the_file_shows_it():
    held = _load("heldout.json")
    worse = copy.deepcopy(held)
    for robot in ("planar3r", "puma560"):
        best = worse[robot]["meta"]["best_amortized"]
        for row in worse[robot]["sets"]["model"]["rows"]:
            if row["method"] == "ej-ritz":  # now lower than the best amortised model
                row["leakage_median"] = 0.0
    assert "second to the planner" not in amortized_sentence(worse)
    fails = copy.deepcopy(held)
    for row in fails["planar3r"]["sets"]["model"]["rows"]:
        if row["method"] == "planner":
            row["failure_rate"] = 0.5
    assert "no failure" not in planner_sentence(fails)
    assert "50 % (3R)" in planner_sentence(fails)
    assert best in amortized_sentence(worse)
