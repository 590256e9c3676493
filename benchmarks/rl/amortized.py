"""Amortised baselines: regression from a path to the planner's optimum (Amos, arXiv 2202.00665).

The planner (:func:`~.planner.plan`) labels training paths (never test paths) with its residual
z* in the chart (:class:`~.chart.ResidualChart`); a model then maps a new path's observation
(:func:`inputs`: its features and sin/cos of q0, what an episode-mode agent sees at its one
decision) to z in one evaluation. Rows ``amortized-<model>``:

* ``constant``: one z for every path, the label with the lowest mean surrogate leakage over all
  training paths (fewest infeasible paths first);
* ``knn``, ``ridge``, ``mlp``: scikit-learn's KNeighborsRegressor, RidgeCV and MLPRegressor on
  standardised inputs, predictions clipped to the box.
"""

from __future__ import annotations

import time

import numpy as np

from ...robots import require_extra
from .chart import ResidualChart
from .paths import ClosedPath
from .planner import surrogate

MODELS = ("constant", "knn", "ridge", "mlp")


def inputs(paths: list[ClosedPath]) -> np.ndarray:
    """(N, F): each path's features and sin, cos of its start q0."""
    return np.array([np.concatenate([p.features(), np.sin(p.q0), np.cos(p.q0)]) for p in paths])


def best_constant(robot, residual_chart: ResidualChart, paths: list[ClosedPath], labels,
                  dt: float = 0.05) -> np.ndarray:
    """The label (or the labels' median) with the fewest infeasible training paths, then the
    lowest mean surrogate leakage over them."""
    candidates = np.vstack([np.median(labels, axis=0), labels])
    L = np.stack([surrogate(robot, residual_chart, p, dt)(candidates) for p in paths])  # (N, C)
    bad = (~np.isfinite(L)).sum(axis=0)
    mean = np.where(np.isfinite(L), L, 0.0).sum(axis=0) / np.maximum(len(paths) - bad, 1)
    return candidates[np.lexsort((mean, bad))[0]]


def fit_model(name: str, X: np.ndarray, Z: np.ndarray, seed: int = 0):
    """A scikit-learn pipeline from inputs X to labels Z."""
    require_extra("rl", "sklearn")
    from sklearn.linear_model import RidgeCV
    from sklearn.neighbors import KNeighborsRegressor
    from sklearn.neural_network import MLPRegressor
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    model = {"knn": lambda: KNeighborsRegressor(min(5, len(X)), weights="distance"),
             "ridge": lambda: RidgeCV(alphas=np.logspace(-3, 3, 13)),
             "mlp": lambda: MLPRegressor(hidden_layer_sizes=(64, 64), max_iter=3000,
                                         random_state=seed, early_stopping=len(X) >= 20),
             }[name]()
    return make_pipeline(StandardScaler(), model).fit(X, Z)


def amortize(robot, residual_chart: ResidualChart, train: list[ClosedPath], labels,
             test: list[ClosedPath]) -> dict[str, dict]:
    """{model: {"z": (T, k) predictions on ``test``, "train_seconds", "infer_seconds_per_path"}}
    for every model of :data:`MODELS`."""
    labels = np.asarray(labels, dtype=float)
    X, Xt = inputs(train), inputs(test)
    out = {}
    for name in MODELS:
        t0 = time.perf_counter()
        if name == "constant":
            z = best_constant(robot, residual_chart, train, labels)
            trained = time.perf_counter() - t0
            t1 = time.perf_counter()
            Z = np.tile(z, (len(test), 1))
        else:
            model = fit_model(name, X, labels)
            trained = time.perf_counter() - t0
            t1 = time.perf_counter()
            Z = np.clip(np.asarray(model.predict(Xt)).reshape(len(test), -1), -1, 1)
        out[name] = {"z": Z, "train_seconds": trained,
                     "infer_seconds_per_path": (time.perf_counter() - t1) / max(len(test), 1)}
    return out
