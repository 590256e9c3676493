"""Speed of the URDF path on the Panda, measured in one run (the ``robots`` extra).

Run: ``python -m ikgym.benchmarks.perf.urdf_speed``. Prints: ``terms`` on 10^4 configurations
(pose and position tasks, beside the PUMA's and the 3R's), the Ritz fit on the Panda's scenario box
until the coefficients are known to 1e-3 relative (the Sobol rule's error estimate), and the
steps per second of Panda-v0 and Planar3R-v0, single and as a Gymnasium sync vector env of 8.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import ikgym.envs  # noqa: F401  (registers the ids)
from ikgym.envs.scenarios_panda import FIT_REGION
from ikgym.fitting import Box, fit
from ikgym.robots import Puma560, panda, planar3r

from .env_speed import single_rate


def best_of(f, repeats: int = 3) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def terms_speed(N: int = 10_000) -> dict:
    rng = np.random.default_rng(0)
    out = {}
    for name, robot in (("panda pose", panda()), ("panda position", panda("position")),
                        ("puma560", Puma560()), ("planar3r", planar3r())):
        lo, hi = robot.joint_limits if robot.joint_limits is not None else (0.0, np.pi / 2)
        q = rng.uniform(lo, hi, (N, robot.n))
        qd = rng.normal(size=(N, robot.n))
        out[f"terms(q, qd) on 1e4, {name} [s]"] = best_of(lambda r=robot, q=q, v=qd: r.terms(q, v))
    return out


def fit_to_relative(robot, rel: float = 1e-3, start: int = 1024, max_points: int = 2**16):
    """Sobol rules doubling from ``start`` until |c(N) - c(N/2)| <= rel max|c|: the time of the
    whole sequence, the points, the estimate and the relative error E/D."""
    t0 = time.perf_counter()
    points = start
    while True:
        report = fit(robot, region=Box(*FIT_REGION), points=points, rule="sobol")
        estimate = report.quadrature_error / np.abs(report.coefficients).max()
        if estimate <= rel or points >= max_points:
            break
        points *= 2
    return {"seconds": time.perf_counter() - t0, "points": report.points,
            "relative_estimate": estimate, "E/D": report.relative_error,
            "single_fit_seconds": report.seconds}


def env_speed() -> dict:
    cases = {
        "Panda-v0 ej": ("ikgym/Panda-v0", {}),
        "Panda-v0 dc": ("ikgym/Panda-v0", {"inverse": "dc"}),
        "Panda-Dynamics-v0 ej": ("ikgym/Panda-Dynamics-v0", {}),
        "Panda-Dynamics-v0 ej mujoco": ("ikgym/Panda-Dynamics-v0", {"backend": "mujoco"}),
        "Planar3R-v0 ej": ("ikgym/Planar3R-v0", {}),
    }
    out = {f"{k} [steps/s]": single_rate(env_id, 100 if "Dynamics" in k else 600, **kwargs)
           for k, (env_id, kwargs) in cases.items()}
    for env_id in ("ikgym/Panda-v0", "ikgym/Planar3R-v0"):
        vec = gym.make_vec(env_id, num_envs=8, vectorization_mode="sync")
        vec.reset(seed=0)
        action = vec.action_space.sample() * 0
        t0 = time.perf_counter()
        for _ in range(100):
            vec.step(action)
        out[f"{env_id} sync vector x8 [env steps/s]"] = 800 / (time.perf_counter() - t0)
        vec.close()
    return out


def main() -> None:
    for k, v in terms_speed().items():
        print(f"{k}: {v:.3f}")
    for task in ("pose", "position"):
        r = fit_to_relative(panda(task))
        print(f"Ritz fit, Panda {task} (s = {panda(task).s}), box +-0.5 rad, to 1e-3 relative: "
              f"{r['seconds']:.2f} s for the doubling sequence, final rule {r['points']} points "
              f"({r['single_fit_seconds']:.2f} s), estimate {r['relative_estimate']:.1e}, "
              f"E/D = {r['E/D']:.3f}")
    for k, v in env_speed().items():
        print(f"{k}: {v:.0f}")


if __name__ == "__main__":
    main()
