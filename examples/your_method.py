"""Benchmark your own method: a damped least squares with a null-space posture term, scored on
paper-v1 and heldout-v1 for the planar 3R and compared with every published row.

    python examples/your_method.py              # the full suites (a few minutes on 2 cores)
    python examples/your_method.py --paths 8    # the first 8 held-out paths of each set

The method imports nothing from ikgym: any object with ``name`` and ``velocity`` is a method.
"""

import argparse

import numpy as np


class DampedPosture:
    """q' = J^T (J J^T + lambda^2 I)^-1 v + (I - J^+ J) k_p (q_rest - q), v = y_d' - g (y - y_d)."""

    name = "dls-posture"

    def __init__(self, damping=0.05, gain=0.5, posture=0.2):
        self.damping, self.gain, self.posture = damping, gain, posture

    def reset(self, robot, q0):
        self.robot, self.q_rest = robot, np.array(q0, dtype=float)

    def velocity(self, q, y_d, yd_dot):
        J = self.robot.jacobian(q)
        v = yd_dot - self.gain * (self.robot.forward(q) - y_d)
        dls = J.T @ np.linalg.solve(J @ J.T + self.damping**2 * np.eye(len(v)), v)
        null = np.eye(len(q)) - np.linalg.pinv(J) @ J
        return dls + null @ (self.posture * (self.q_rest - q))


def main(argv=None):
    from ikgym.benchmarks import compare, evaluate  # the benchmark, not the method, needs ikgym
    from ikgym.benchmarks.protocol.compare import markdown

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--paths", type=int, help="held-out paths per set (default: all 64)")
    parser.add_argument("--paper-suite", default="paper-v1")
    parser.add_argument("--out", default="results")
    args = parser.parse_args(argv)
    for suite in (args.paper_suite, "heldout-v1"):
        results = evaluate(DampedPosture(), suite, "planar3r", paths=args.paths)
        path = results.save(f"{args.out}/{results.method}.{suite}.planar3r.json")
        plot = f"{args.out}/{results.method}.{suite}.planar3r.png"
        table = compare(results, plot=plot if suite.startswith("heldout") else None)
        print(markdown(table))
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
