"""Why the 3R hold rows of the EJ maps change between engines: the hold is chaotic.

The leaderboard's 3R hold (10 s, the printed Gamma_0) runs the ``ej-ritz`` and
``ej-ritz-fourier1`` maps far outside the fitted region, near extended singularities. This
study runs each hold on the compiled engine and on the numpy reference, and on the compiled
engine with c scaled by 1 +- 1e-12 and 1 + 1e-9, and reports the separation of the two
engines' joint paths over time and its growth rate (a finite-time Lyapunov exponent, fitted
where the separation lies between 1e-13 and 1e-3 rad).

Run: ``python -m ikgym.benchmarks.studies.hold_sensitivity --out FILE``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ...fitting import AugmentingMap
from ...fitting.files import write_atomic
from ...robots import make_robot
from ..methods import BASELINES
from ..scenarios import make_env, metrics, rollout

METHODS = ("ej-ritz", "ej-ritz-fourier1")
RUNS = (("numba", 0.0), ("numpy", 0.0), ("numba", 1e-12), ("numba", -1e-12), ("numba", 1e-9))


def hold(method: str, kernel: str, scale: float) -> tuple[dict, np.ndarray, np.ndarray]:
    m = BASELINES[method]
    fitted = m.ritz_map(make_robot("planar3r"), 1e-4)
    assert fitted is not None
    ritz = AugmentingMap(fitted.basis, fitted.coefficients * (1 + scale))
    env = make_env("hold", "planar3r", m.inverse, ritz, False, 10, **m.env_kwargs)
    if kernel == "numpy":  # the numpy reference path of the same env
        env.unwrapped.core._kernel = False
    trace = rollout(env, m.make_policy(env), 0)
    return {**metrics("hold", trace), "engine": env.unwrapped.core.engine}, trace.t, trace.q


def study() -> dict:
    out: dict = {}
    for method in METHODS:
        runs = [(kernel, scale, *hold(method, kernel, scale)) for kernel, scale in RUNS]
        (_, _, _, t, a), (_, _, _, _, b) = runs[0], runs[1]
        k = min(len(a), len(b))
        gap = np.linalg.norm(a[:k] - b[:k], axis=-1)
        fit = (gap > 1e-13) & (gap < 1e-3)
        rate = float(np.polyfit(t[:k][fit], np.log(gap[fit]), 1)[0]) if fit.sum() > 2 else None
        out[method] = {
            "runs": [{"kernel": kernel, "c_scale": 1 + scale, **fig}
                     for kernel, scale, fig, _, _ in runs],
            "separation": {f"{s:g}": float(gap[np.searchsorted(t[:k], s)])
                           for s in (0.5, 1, 2, 3, 4) if np.searchsorted(t[:k], s) < k},
            "lyapunov_per_s": rate,
            "doubling_s": None if not rate else float(np.log(2) / rate)}
    return out


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="the JSON file to write")
    args = parser.parse_args(argv)
    result = study()
    write_atomic(Path(args.out), json.dumps(result, indent=1) + "\n")
    print(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
