"""The held-out endpoints of one test set's units: failure, the median leakage (a stopped run at
+inf) and the mean over the runs that closed (:mod:`.results` explains them)."""

from __future__ import annotations

import math

import numpy as np

#: the held-out run's K closed cycles of its path
CYCLES = 3
#: a path whose joint path ends further than this from q(0) after K cycles is unclosed
UNCLOSED = 1e-3


def failed(unit: dict) -> bool:
    """Whether a held-out unit is a failure: not closed, stopped singular or by the method."""
    return bool(unit.get("failed") or unit.get("singular") or unit.get("drift_K") is None
                or unit["drift_K"] > UNCLOSED)


def stopped(unit: dict) -> bool:
    """Whether a held-out run stopped before its end (singular, diverged, by the method)."""
    return bool(unit.get("failed") or unit.get("singular") or unit.get("leakage") is None)


def median_leakage(units: list[dict]) -> np.ndarray:
    """The per-path leakage of the median endpoint: +inf for a run that stopped."""
    return np.array([math.inf if stopped(u) else u["leakage"] for u in units])


def path_summary(units: list[dict]) -> dict:
    """The endpoints of one test set's units (module docstring)."""
    fails = np.array([failed(u) for u in units])
    L = median_leakage(units)
    closed = L[~fails]
    return {"paths": len(units), "failure_rate": float(fails.mean()),
            "leakage_median": float(np.median(L)) if np.isfinite(np.median(L)) else None,
            "leakage_closed_mean": float(closed.mean()) if closed.size else None,
            "drift_median": float(np.median([u["drift_K"] if u["drift_K"] is not None
                                             else math.inf for u in units])),
            "method_failures": int(sum(bool(u.get("failed")) for u in units))}
