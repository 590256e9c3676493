"""Development stays off the test sets: the seeds of the test, validation, fit and label paths
differ, and no development script (the studies, the tuners) reads the test seed or the test
sets; the modules that do are the held-out scoring and studies that only measure on it."""

from __future__ import annotations

import ast
from pathlib import Path

from ikgym.benchmarks.paths.closed import TEST_SEED, VALIDATION_SEED
from ikgym.benchmarks.protocol.suites import HELDOUT_SETS
from ikgym.benchmarks.rl import heldout

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
#: the names that reach the test sets
TEST_NAMES = {"TEST_SEED", "TEST_SETS", "HELDOUT_SETS", "test_set", "test_set_for"}
#: modules that read them, each for a reason that is no tuning
READERS = {
    "paths/closed.py": "defines them",
    "protocol/suites.py": "the heldout-v1 suite: draws the test sets and checks their sha256",
    "rl/heldout.py": "scores every method on the test sets",
    "rl/commands.py": "the ikgym heldout command's options",
    "studies/heldout_planner.py": "re-scores the planner on the published test sets",
    "studies/planner_rounding.py": "measures the planner's reproducibility on the test sets",
    "studies/heldout_speed.py": "times the held-out scoring",
    "studies/planner_speed.py": "times the planner",
    "protocol/results.py": "evaluate() on a suite, the held-out one among them",
    "protocol/compare.py": "compares results on a suite's published test sets",
    "rl/amortized_study.py": "measures the amortised models' choices on the published test set",
    "perf/blend_speed.py": "times the blend rows on the published test set",
    "studies/publish.py": "copies the published test sets",
    "studies/label_sweep.py": "measures the amortised models against their label count",
    "studies/mismatch.py": "scores every method on the test sets with the plant off the model",
    "studies/rl_budget.py": "scores agents of other budgets on the published test set",
    "studies/regenerate.py": "names the test-set files ikgym heldout draws, to publish them",
}


def _names(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    found = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    found |= {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    found |= {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) for a in n.names}
    files = any(isinstance(n, ast.Constant) and isinstance(n.value, str)
                and "heldout_paths_" in n.value for n in ast.walk(tree))
    return (found & TEST_NAMES) | ({"heldout_paths_"} if files else set())


def test_the_seeds_of_test_validation_fit_and_labels_differ():
    test = {s.seed for s in HELDOUT_SETS}
    assert TEST_SEED in test
    development = {VALIDATION_SEED, heldout.FIT_SEED, heldout.LABEL_SEED}
    assert len(development) == 3 and not development & test


def test_no_development_script_reads_the_test_sets():
    readers = {str(p.relative_to(BENCHMARKS)) for p in BENCHMARKS.rglob("*.py") if _names(p)}
    assert readers <= set(READERS), sorted(readers - set(READERS))
    assert "studies/planner_gap.py" not in readers  # it develops the planner: validation paths
