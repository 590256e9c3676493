"""The comparison of a fresh held-out run with the published one (studies/heldout_reproduce)."""

import pytest

from ikgym.benchmarks.studies.heldout_reproduce import compare


def run(leakages: dict, sha="abc") -> dict:
    per_path = {m: [{"leakage": x, "singular": x > 10} for x in xs] for m, xs in leakages.items()}
    return {"planar3r": {"meta": {}, "sets": {"model": {"test_set_sha256": sha,
                                                        "per_path": per_path}}}}


def test_units_are_compared_one_by_one():
    old = run({"ej-ritz": [1.0, 2.0, 3.0], "dc": [1.0, 20.0], "gone": [1.0]})
    new = run({"ej-ritz": [1.0, 2.0 + 1e-12, 3.0], "dc": [1.5, 20.0], "new": [1.0]})
    rows = compare(old, new)["planar3r"]["model"]
    assert set(rows) == {"ej-ritz", "dc"}  # methods on one side only are left out
    assert rows["ej-ritz"]["agree"] == 3 and rows["ej-ritz"]["max_relative_difference"] < 1e-9
    assert rows["dc"]["agree"] == 1 and rows["dc"]["max_relative_difference"] == pytest.approx(0.5)
    assert rows["dc"]["published"] == {"mean": 10.5, "median": 10.5, "singular": 1}
    assert rows["dc"]["fresh"]["mean"] == pytest.approx(10.75)


def test_runs_on_different_test_sets_are_refused():
    with pytest.raises(ValueError, match="different test sets"):
        compare(run({"dc": [1.0]}), run({"dc": [1.0]}, sha="other"))
