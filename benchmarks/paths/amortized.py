"""Amortised baselines: regression from a path to the planner's optimum (Amos, arXiv 2202.00665).

The planner (:func:`~.planner.plan`) labels training paths (never test paths) with its residual
z* in the chart (:class:`~.chart.ResidualChart`); a model then maps a new path's observation
(:func:`inputs`: its features and sin/cos of q0, what an episode-mode agent sees at its one
decision) to z in one evaluation. Rows ``amortized-<model>``:

* ``constant``: one z for every path, the label with the lowest mean surrogate leakage over all
  training paths (fewest infeasible paths first);
* ``knn``, ``ridge``, ``mlp``: scikit-learn's KNeighborsRegressor, RidgeCV and MLPRegressor on
  standardised inputs, predictions clipped to the box;
* ``grad``: no labels. z = tanh(W u + b) on the standardised inputs u, trained by L-BFGS on the
  mean quasi-static surrogate leakage of the training paths (:class:`SurrogateObjective`), the
  surrogate's gradient in z by finite differences chained through the model.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import minimize

from ...robots import require_extra
from .chart import ResidualChart
from .closed import ClosedPath
from .planner import surrogate

MODELS = ("constant", "knn", "ridge", "mlp", "grad")
#: the models trained on the planner's labels (``grad`` descends the surrogate instead)
LABELLED = ("constant", "knn", "ridge", "mlp")
#: the grad model's cost of a path where z is infeasible, its weight decay on W (both in units
#: of the Ritz map's mean training leakage) and its finite-difference step in z
INFEASIBLE, DECAY, EPS = 10.0, 1e-3, 1e-5
#: most candidates the constant model scores (the labels' median and the first labels)
CONSTANT_CANDIDATES = 128


def inputs(paths: list[ClosedPath]) -> np.ndarray:
    """(N, F): each path's features and sin, cos of its start q0."""
    return np.array([np.concatenate([p.features(), np.sin(p.q0), np.cos(p.q0)]) for p in paths])


def best_constant(robot, residual_chart: ResidualChart, paths: list[ClosedPath], labels,
                  dt: float = 0.05) -> np.ndarray:
    """The label (or the labels' median) with the fewest infeasible training paths, then the
    lowest mean surrogate leakage over them; the candidates are the median and the first
    :data:`CONSTANT_CANDIDATES` - 1 labels (every candidate is scored on every path: the cost
    grows as paths x candidates)."""
    candidates = np.vstack([np.median(labels, axis=0), labels[:CONSTANT_CANDIDATES - 1]])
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


class SurrogateObjective:
    """J(theta) = mean_i L_i(z_i) / L0 + DECAY / 2 |W|^2 over the training paths, with
    z_i = tanh(W u_i + b), u the standardised inputs, L_i the quasi-static surrogate leakage of
    path i (:func:`~.planner.surrogate`) and L0 its mean at z = 0 (the Ritz map) over the paths
    where that is finite. A path where z_i is infeasible costs :data:`INFEASIBLE` (no
    gradient): ten times an average path, so the line search backs off from leaving the
    feasible set, while the objective keeps a scale at which L-BFGS's relative stopping test
    still sees the leakage (a penalty of :data:`~.planner.SINGULAR` would swamp it).

    dJ/dtheta chains g_i = dL_i/dz_i (central differences of step :data:`EPS`; one-sided where
    one probe is infeasible, 0 where both are) through dz/dtheta = (1 - z^2) [u^T, 1]."""

    def __init__(self, robot, residual_chart: ResidualChart, paths: list[ClosedPath],
                 dt: float = 0.05):
        X = inputs(paths)
        self.mean, self.std = X.mean(axis=0), np.maximum(X.std(axis=0), 1e-9)
        self.U = np.hstack([self.standardise(X), np.ones((len(paths), 1))])  # (N, F + 1)
        self.k = residual_chart.k
        self.f = [surrogate(robot, residual_chart, p, dt) for p in paths]
        self.evaluations = 0
        L0 = np.array([f(np.zeros(self.k))[0] for f in self.f])
        self.scale = float(np.mean(L0[np.isfinite(L0)])) if np.isfinite(L0).any() else 1.0

    @property
    def size(self) -> int:
        return self.k * self.U.shape[1]

    def standardise(self, X: np.ndarray) -> np.ndarray:
        return (X - self.mean) / self.std

    def predict(self, theta: np.ndarray, U: np.ndarray) -> np.ndarray:
        """z (N, k) of inputs U (N, F + 1) under theta = [W | b] (k, F + 1), raveled."""
        return np.tanh(U @ theta.reshape(self.k, -1).T)

    def losses(self, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each path's surrogate leakage at z_i (inf if infeasible) and its gradient g_i."""
        eye = EPS * np.eye(self.k)
        L, G = np.empty(len(Z)), np.zeros_like(Z)
        for i, (f, z) in enumerate(zip(self.f, Z, strict=True)):
            v = f(np.vstack([z, z + eye, z - eye]))
            self.evaluations += len(v)
            L[i], up, down = v[0], v[1:self.k + 1], v[self.k + 1:]
            both, only_up = np.isfinite(up) & np.isfinite(down), np.isfinite(up)
            with np.errstate(invalid="ignore"):  # inf - inf where a probe is infeasible
                G[i] = np.where(both, (up - down) / (2 * EPS),
                                np.where(only_up, (up - L[i]) / EPS, (L[i] - down) / EPS))
        return L, np.where(np.isfinite(G) & np.isfinite(L)[:, None], G, 0.0)

    def __call__(self, theta: np.ndarray) -> tuple[float, np.ndarray]:
        Z = self.predict(theta, self.U)
        L, G = self.losses(Z)
        cost = np.where(np.isfinite(L), L / self.scale, INFEASIBLE)
        W = theta.reshape(self.k, -1)[:, :-1]
        dz = G * (1 - Z**2) / self.scale / len(Z)  # dJ/d(W u + b), (N, k)
        grad = dz.T @ self.U
        grad[:, :-1] += DECAY * W
        return float(cost.mean() + DECAY / 2 * np.sum(W**2)), grad.ravel()


def train_by_gradient(robot, residual_chart: ResidualChart, paths: list[ClosedPath],
                      dt: float = 0.05, maxiter: int = 50):
    """(objective, theta) of the ``grad`` model: L-BFGS on :class:`SurrogateObjective` from
    theta = 0 (z = 0, the Ritz map, on every path)."""
    objective = SurrogateObjective(robot, residual_chart, paths, dt)
    result = minimize(objective, np.zeros(objective.size), jac=True, method="L-BFGS-B",
                      options={"maxiter": maxiter})
    return objective, result.x


#: trained grad models, keyed on the robot, the chart and the training paths: ``heldout`` calls
#: :func:`amortize` once per test set with the same training paths
_TRAINED: dict = {}


def trained_by_gradient(robot, residual_chart: ResidualChart, paths: list[ClosedPath]):
    """(objective, theta, training seconds) of :func:`train_by_gradient`, trained once per
    robot, chart and training paths in this process."""
    key = (repr(robot), residual_chart.kappa, residual_chart.ritz.coefficients.tobytes(),
           tuple(paths))
    if key not in _TRAINED:
        t0 = time.perf_counter()
        objective, theta = train_by_gradient(robot, residual_chart, paths)
        _TRAINED[key] = (objective, theta, time.perf_counter() - t0)
    return _TRAINED[key]


def amortize(robot, residual_chart: ResidualChart, train: list[ClosedPath], labels,
             test: list[ClosedPath]) -> dict[str, dict]:
    """{model: {"z": (T, k) predictions on ``test``, "train_seconds", "uses_labels",
    "infer_seconds_per_path"}} for every model of :data:`MODELS`."""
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
        elif name == "grad":
            objective, theta, trained = trained_by_gradient(robot, residual_chart, train)
            t1 = time.perf_counter()
            U = np.hstack([objective.standardise(Xt), np.ones((len(test), 1))])
            Z = objective.predict(theta, U)
        else:
            model = fit_model(name, X, labels)
            trained = time.perf_counter() - t0
            t1 = time.perf_counter()
            Z = np.clip(np.asarray(model.predict(Xt)).reshape(len(test), -1), -1, 1)
        out[name] = {"z": Z, "train_seconds": trained, "uses_labels": name in LABELLED,
                     "infer_seconds_per_path": (time.perf_counter() - t1) / max(len(test), 1)}
    return out
