"""The shipped Ritz baselines of the registered envs (envs/baselines.json) are what a fresh fit
gives, and the envs use them."""

from __future__ import annotations

import json

import numpy as np

from ikgym.envs import baselines, ritz_map_for
from ikgym.robots import make_robot


def test_every_shipped_baseline_is_a_fresh_fit():
    shipped = json.loads(baselines.FILE.read_text())
    fresh = baselines.fit_all()
    assert sorted(shipped) == sorted(fresh)
    for name, data in fresh.items():
        np.testing.assert_allclose(shipped[name]["coefficients"], data["coefficients"],
                                   rtol=1e-12, atol=1e-15)
        assert {k: v for k, v in shipped[name].items() if k != "coefficients"} == \
            {k: v for k, v in data.items() if k != "coefficients"}


def test_the_envs_take_the_shipped_baseline_and_fit_any_other():
    for name, basis, degree, tol in baselines.SHIPPED:
        robot = make_robot(name)
        shipped = baselines.shipped(robot, basis, degree, tol)
        assert shipped is not None
        np.testing.assert_array_equal(ritz_map_for(robot, basis, degree, tol).coefficients,
                                      shipped.coefficients)
    assert baselines.shipped(make_robot("planar3r"), "polynomial", 2, 1e-4) is None
