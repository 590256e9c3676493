"""Uncertainty over test paths and training seeds together: a paired, hierarchical bootstrap.

A method's per-path results form a (seeds, paths) array (one row for a deterministic method).
Its score is the mean over both. Both levels vary: the test paths are a sample of the path
distribution, the seeds a sample of training runs. :func:`bootstrap_means` resamples the paths
(with replacement), then, within the resampled set, the seeds; two methods compared on the same
paths get the *same* path indices in every replicate (paired), so the variation of the paths
both methods share cancels from their difference (:func:`paired`).
"""

from __future__ import annotations

import numpy as np
from scipy import stats

#: bootstrap replicates (a 95 % percentile interval is stable to ~2 digits at this count)
REPLICATES = 2000
SEED = 0
#: per-path leakages this close (relative) are a tie of the sign test (rounding, not a method)
TIE = 1e-9


def _as_2d(values) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    return v[None] if v.ndim == 1 else v


def bootstrap_means(values, path_index: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(R,) means of ``values`` (seeds, paths) over the replicates' path indices (R, P), the
    seeds resampled within each replicate."""
    v = _as_2d(values)
    S = v.shape[0]
    seeds = rng.integers(0, S, (len(path_index), S)) if S > 1 else np.zeros((len(path_index),
                                                                             1), int)
    per_seed = v[:, path_index].mean(axis=-1)  # (S, R): each seed's mean on the replicate paths
    return np.take_along_axis(per_seed.T, seeds, axis=1).mean(axis=1)


def path_replicates(paths: int, replicates: int = REPLICATES, seed: int = SEED) -> np.ndarray:
    """(R, P) path indices drawn with replacement: one draw shared by every method."""
    return np.random.default_rng(seed).integers(0, paths, (replicates, paths))


def interval(values, path_index: np.ndarray, seed: int = SEED) -> tuple[float, float, float]:
    """(mean, lo, hi): the mean over seeds and paths and its 95 % hierarchical-bootstrap
    percentile interval."""
    b = bootstrap_means(values, path_index, np.random.default_rng(seed + 1))
    lo, hi = np.percentile(b, [2.5, 97.5])
    return float(_as_2d(values).mean()), float(lo), float(hi)


def paired(a, b, path_index: np.ndarray, seed: int = SEED) -> dict:
    """Method ``a`` against ``b`` on the same paths: the mean difference a - b with its 95 %
    bootstrap interval and two-sided bootstrap p-value, and the Wilcoxon signed-rank p-value
    of the per-path (seed-averaged) differences."""
    rng = np.random.default_rng(seed + 2)
    d = bootstrap_means(a, path_index, rng) - bootstrap_means(b, path_index, rng)
    per_path = _as_2d(a).mean(axis=0) - _as_2d(b).mean(axis=0)
    p_boot = float(min(1.0, 2 * min(np.mean(d <= 0), np.mean(d >= 0))))
    nonzero = per_path[np.abs(per_path) > 1e-12]
    p_w = float(stats.wilcoxon(nonzero).pvalue) if nonzero.size >= 6 else None
    lo, hi = np.percentile(d, [2.5, 97.5])
    return {"difference": float(per_path.mean()), "lo": float(lo), "hi": float(hi),
            "p_bootstrap": p_boot, "p_wilcoxon": p_w,
            "better_paths": int(np.sum(per_path < -1e-12)),
            "worse_paths": int(np.sum(per_path > 1e-12))}


def paired_paths(a, failed_a, b, failed_b, seed: int = SEED) -> dict:
    """The primary endpoints' paired tests of method ``a`` against ``b`` on the same paths.

    ``a``, ``b``: per-path leakage, +inf for a run that stopped; ``failed_a``, ``failed_b``:
    per-path failure. Failure: the paths where exactly one of the two fails and the exact
    binomial (McNemar) p-value of that split. Leakage: the sign test (exact binomial on the
    paths where one is lower; a stopped run counts at +inf), the Wilcoxon signed-rank p-value
    and a 95 % bootstrap interval of the median difference ``a - b`` over the paths where both
    completed."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    fa, fb = np.asarray(failed_a, dtype=bool), np.asarray(failed_b, dtype=bool)
    only_a, only_b = int(np.sum(fa & ~fb)), int(np.sum(~fa & fb))
    out: dict = {"paths": int(a.size), "fails_only_mine": only_a, "fails_only_theirs": only_b,
                 "p_failure": float(stats.binomtest(only_a, only_a + only_b).pvalue)
                 if only_a + only_b else None}
    with np.errstate(invalid="ignore"):
        tie = (a == b) | np.isclose(a, b, rtol=TIE, atol=0)
        both = np.isfinite(a) & np.isfinite(b)
        d = np.where(tie, 0.0, a - b)[both]
    lower, higher = int(np.sum((a < b) & ~tie)), int(np.sum((a > b) & ~tie))
    out.update(lower=lower, higher=higher,
               p_sign=float(stats.binomtest(lower, lower + higher).pvalue)
               if lower + higher else None)
    out["median_difference"] = float(np.median(d)) if d.size else None
    out["p_wilcoxon"] = out["ci95"] = None
    if np.count_nonzero(d) >= 6:
        out["p_wilcoxon"] = float(stats.wilcoxon(d[d != 0]).pvalue)
    if d.size >= 6 and np.ptp(d) > 0:
        ci = stats.bootstrap((d,), np.median, n_resamples=REPLICATES, method="percentile",
                             random_state=np.random.default_rng(seed)).confidence_interval
        out["ci95"] = [float(ci.low), float(ci.high)]
    return out
