"""The amortised baselines: the model trained by gradient through the quasi-static surrogate."""

import json

import numpy as np
import pytest

from ikgym.benchmarks.paths import amortized as A
from ikgym.benchmarks.paths.chart import chart
from ikgym.benchmarks.paths.closed import PathSampler
from ikgym.benchmarks.paths.planner import surrogate


@pytest.fixture(scope="module")
def problem():
    sampler = PathSampler("planar3r", criteria="map")
    paths = sampler.sample(np.random.default_rng(3), 4)
    return sampler.robot, chart("planar3r", sampler.ritz_map), paths


def test_the_chained_gradient_is_the_objectives_finite_difference(problem):
    robot, residual_chart, paths = problem
    objective = A.SurrogateObjective(robot, residual_chart, paths)
    rng = np.random.default_rng(0)
    theta = 0.01 * rng.standard_normal(objective.size)
    value, grad = objective(theta)
    assert np.all(np.isfinite(objective.losses(objective.predict(theta, objective.U))[0]))
    for _ in range(3):  # directional derivatives along random directions
        v = rng.standard_normal(objective.size)
        v /= np.linalg.norm(v)
        h = 1e-4
        fd = (objective(theta + h * v)[0] - objective(theta - h * v)[0]) / (2 * h)
        np.testing.assert_allclose(grad @ v, fd, rtol=2e-3, atol=1e-6)


def test_the_surrogates_z_gradient_does_not_depend_on_the_step(problem):
    """g_i at EPS agrees with a central difference ten times wider: no Newton noise in it."""
    robot, residual_chart, paths = problem
    objective = A.SurrogateObjective(robot, residual_chart, paths)
    z = np.full((len(paths), residual_chart.k), 0.05)
    L, G = objective.losses(z)
    assert np.all(np.isfinite(L))
    eye = 10 * A.EPS * np.eye(residual_chart.k)
    wide = np.array([(surrogate(robot, residual_chart, p, 0.05)(zi + eye)
                      - surrogate(robot, residual_chart, p, 0.05)(zi - eye)) / (20 * A.EPS)
                     for p, zi in zip(paths, z, strict=True)])
    np.testing.assert_allclose(G, wide, rtol=1e-3, atol=1e-6)


def test_gradient_training_lowers_the_training_leakage_below_the_ritz_map(problem):
    robot, residual_chart, paths = problem
    objective, theta = A.train_by_gradient(robot, residual_chart, paths, maxiter=10)
    zero, _ = objective(np.zeros(objective.size))
    trained, _ = objective(theta)
    assert trained < zero
    Z = objective.predict(theta, objective.U)
    assert np.all(np.abs(Z) < 1) and Z.shape == (len(paths), residual_chart.k)


def test_amortize_has_a_grad_row_that_uses_no_labels(problem, monkeypatch):
    robot, residual_chart, paths = problem
    monkeypatch.setattr(A, "MODELS", ("constant", "grad"))
    labels = np.zeros((len(paths), residual_chart.k))
    out = A.amortize(robot, residual_chart, paths[:3], labels[:3], paths[3:])
    assert out["grad"]["z"].shape == (1, residual_chart.k) and not out["grad"]["uses_labels"]
    assert out["constant"]["uses_labels"] and out["grad"]["train_seconds"] > 0
    again = A.amortize(robot, residual_chart, paths[:3], labels[:3], paths[2:])  # another set
    # trained once: the same theta, so the same z up to the rounding of U @ theta^T, which BLAS
    # may sum in another order for another number of rows
    np.testing.assert_allclose(again["grad"]["z"][1:], out["grad"]["z"], rtol=1e-14, atol=0)
    assert again["grad"]["train_seconds"] == out["grad"]["train_seconds"]


def test_the_study_scores_the_published_labels_models_on_the_published_test_set(monkeypatch):
    from pathlib import Path

    from ikgym.benchmarks.rl import amortized_study

    monkeypatch.setattr(A, "MODELS", ("constant", "ridge"))
    results = Path(__file__).resolve().parents[1] / "docs" / "results"
    rows = amortized_study.study("puma560", results)
    n = len(json.loads((results / "heldout_paths_puma560.json").read_text())["paths"])
    assert [r["model"] for r in rows] == ["z = 0 (ej-ritz)", "constant", "ridge"]
    for r in rows:  # the median of n non-negative leakages is at most their sum
        assert 0 <= r["infeasible"] < r["paths"] == n and 0 < r["median"] <= r["mean"] * n
