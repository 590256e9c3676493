"""Speed of the URDF path on the Panda, measured in one run (the ``robots`` extra).

Run: ``python -m ikgym.benchmarks.perf.urdf_speed [--out docs/results/urdf_speed.json]
[--quick]``. Prints, from one run: the cost per configuration of the compiled kinematic tree
(``robots.tree``: k, J, J'q', M, the bias) beside Pinocchio's ``computeAllTerms`` called in a loop
(and the numpy path's ``terms``, which adds the frame quantities); single-env steps/s of
Panda-v0, Panda-Dynamics-v0 and Puma560-Dynamics-v0 with the compiled step ("after") and the numpy
path ("before", ``kernel="numpy"``) beside Acrobot-v1; ``terms`` on 10^4 configurations; the Ritz
fit on the Panda's scenario box until the coefficients are known to 1e-3 relative; and the
steps per second of Panda-v0 and Planar3R-v0 as a Gymnasium sync vector env of 8. ``--out``
writes the figures as JSON with the command, commit, versions, machine and wall time.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import ikgym.envs  # noqa: F401  (registers the ids)
from ikgym.envs.scenarios_panda import FIT_REGION
from ikgym.fitting import Box, fit
from ikgym.robots import Puma560, panda, planar3r

from ..provenance import write_result
from .env_speed import single_rate

#: the envs of issue 19's URDF/PUMA rows: (label, id, kwargs, steps per timed round)
ENVS: tuple[tuple[str, str, dict, int], ...] = (("Panda-v0 ej", "ikgym/Panda-v0", {}, 2000),
        ("Panda-Dynamics-v0 ej", "ikgym/Panda-Dynamics-v0", {}, 500),
        ("Puma560-Dynamics-v0 ej", "ikgym/Puma560-Dynamics-v0", {}, 2000))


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


def kernel_speed(N: int = 10_000) -> dict:
    """Microseconds per configuration of k, J, J'q', M and the bias: the compiled tree over a
    batch (one call), Pinocchio's computeAllTerms in a Python loop (M, nle and the joint
    Jacobians, no frame quantities), and the numpy path's ``terms`` (computeAllTerms plus the
    frame's placement, Jacobian and classical acceleration, per configuration)."""
    import pinocchio as pin

    from ikgym.robots import ur5, xarm7
    from ikgym.robots.tree import tree_terms

    rng = np.random.default_rng(0)
    out = {}
    for name, robot in (("panda pose", panda()), ("panda position", panda("position")),
                        ("xarm7 pose", xarm7()), ("ur5 position", ur5())):
        assert robot.joint_limits is not None  # URDF arms have limits
        lo, hi = robot.joint_limits
        q, qd = rng.uniform(lo, hi, (N, robot.n)), rng.normal(size=(N, robot.n))
        _, (P1, P2, _, _) = robot.compiled_model()
        n, m = robot.n, robot.m
        bufs = (np.empty((N, m)), np.empty((N, m, n)), np.empty((N, n, n)), np.empty((N, m)),
                np.empty((N, n)))
        tree_terms(q[:2], qd[:2], P1, P2, *(b[:2] for b in bufs))  # compile
        model, data = robot._model, robot._model.createData()

        def pinocchio_loop(model=model, data=data, q=q, qd=qd):
            for k in range(N):
                pin.computeAllTerms(model, data, q[k], qd[k])

        per = 1e6 / N
        out[name] = {
            "compiled tree [us/config]": per * best_of(
                lambda q=q, qd=qd, P1=P1, P2=P2, b=bufs: tree_terms(q, qd, P1, P2, *b)),
            "pinocchio computeAllTerms loop [us/config]": per * best_of(pinocchio_loop),
            "numpy path terms [us/config]": per * best_of(
                lambda r=robot, q=q, qd=qd: r.terms(q, qd), repeats=1),
        }
    return out


def env_rates(quick: bool = False) -> dict:
    """Single-env steps/s, compiled ("after") and numpy ("before"), each beside Acrobot-v1
    measured just before and just after it (the ratio is to their mean: on a shared machine
    the load moves between measurements)."""
    scale = 0.2 if quick else 1.0

    def acrobot():
        return single_rate("Acrobot-v1", int(5000 * scale))

    out: dict[str, float | dict] = {}
    rates = [acrobot()]
    for label, env_id, kwargs, steps in ENVS:
        after = single_rate(env_id, max(20, int(steps * scale)), **kwargs)
        rates.append(acrobot())
        before = single_rate(env_id, max(10, int(steps * scale / 20)), kernel="numpy", **kwargs)
        rates.append(acrobot())
        ref_after, ref_before = (rates[-3] + rates[-2]) / 2, (rates[-2] + rates[-1]) / 2
        out[label] = {"after [steps/s]": after, "before [steps/s]": before,
                      "Acrobot-v1 beside after [steps/s]": ref_after,
                      "Acrobot-v1 beside before [steps/s]": ref_before,
                      "after vs Acrobot": after / ref_after,
                      "before vs Acrobot": before / ref_before, "speed-up": after / before}
    out["Acrobot-v1 [steps/s]"] = float(np.median(rates))
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m ikgym.benchmarks.perf.urdf_speed")
    p.add_argument("--out", help="write the figures as JSON (e.g. docs/results/urdf_speed.json)")
    p.add_argument("--quick", action="store_true", help="fewer steps; kernel and env figures only")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    results: dict = {"kernel": kernel_speed(2_000 if args.quick else 10_000)}
    for name, figures in results["kernel"].items():
        print(f"{name}: " + ", ".join(f"{k} {v:.2f}" for k, v in figures.items()))
    results["envs"] = env_rates(args.quick)
    print(f"Acrobot-v1: {results['envs']['Acrobot-v1 [steps/s]']:.0f} steps/s (median)")
    for label, *_ in ENVS:
        r = results["envs"][label]
        print(f"{label}: {r['after [steps/s]']:.0f} steps/s ({r['after vs Acrobot']:.3f}x "
              f"Acrobot), numpy path {r['before [steps/s]']:.0f} ({r['before vs Acrobot']:.4f}x),"
              f" {r['speed-up']:.0f}x faster")
    if not args.quick:
        results["terms on 1e4 [s]"] = terms_speed()
        for k, v in results["terms on 1e4 [s]"].items():
            print(f"{k}: {v:.3f}")
        results["fits"] = {}
        for task in ("pose", "position"):
            r = fit_to_relative(panda(task))
            results["fits"][f"panda {task}"] = r
            print(f"Ritz fit, Panda {task} (s = {panda(task).s}), box +-0.5 rad, to 1e-3 "
                  f"relative: {r['seconds']:.2f} s for the doubling sequence, final rule "
                  f"{r['points']} points ({r['single_fit_seconds']:.2f} s), estimate "
                  f"{r['relative_estimate']:.1e}, E/D = {r['E/D']:.3f}")
        results["vector"] = env_speed()
        for k, v in results["vector"].items():
            print(f"{k}: {v:.0f}")
    if args.out:
        write_result(args.out, "urdf_speed", argv, time.perf_counter() - t0, results)


if __name__ == "__main__":
    main()
