"""Fit and save a Ritz map for an arm read from a URDF (the Franka Panda), then load it back.

Needs the robots extra. ``python examples/fit_urdf_map.py [POINTS] [OUT]`` (default 8192 Sobol
points, ``results/panda_map.json``). The region is the Panda's joint-limit box; the map is
plain JSON.
"""

import sys
from pathlib import Path

import numpy as np

from ikgym.fitting import AugmentingMap, fit
from ikgym.robots import panda

points = int(sys.argv[1]) if len(sys.argv) > 1 else 8192
out = Path(sys.argv[2] if len(sys.argv) > 2 else "results/panda_map.json")
out.parent.mkdir(parents=True, exist_ok=True)

arm = panda()  # pose task (m = 6) of the 7-joint arm: one degree of redundancy, s = 1
lo, hi = arm.joint_limits
q = np.random.default_rng(0).uniform(lo, hi, (5, arm.n))  # a batch: leading axes are the batch
terms = arm.terms(q, np.zeros_like(q))  # y, J, M, J'q', C q' + D in one pass
print(f"{arm.n} joints, task dimension {terms.J.shape[-2]}, inertia {terms.M.shape}")

report = fit(arm, points=points)  # Sobol over arm.joint_limits
print(report.summary())
report.map.save(out)
again = AugmentingMap.load(out)
assert np.allclose(again.coefficients, report.map.coefficients)
print(f"saved and reloaded {out}: c = {np.round(np.ravel(again.coefficients), 4)}")
