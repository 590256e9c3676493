"""Independent check of the planar-arm dynamics: the Lagrangian model against pymunk.

The model (``PlanarArm.acceleration``, i.e. M, C and D in relative joint coordinates) is
integrated with DOP853 at rtol = atol = 1e-10, so its trajectory is exact for our purposes.
pymunk simulates the same rods as free bodies tied by pivot constraints and integrates with
semi-implicit Euler, which is first order in the step h. What was measured (max |q_pymunk -
q_model| over 20 samples in 1 s, unit 3R unless stated):

====================================  ==========  ==========  =====  ===========
scenario                              h = 2e-4    h = 1e-4    ratio  Richardson
====================================  ==========  ==========  =====  ===========
q0 (0.3, 0.5, 0.7), qd0 (.5, -1, 1.5)  7.2e-3      3.6e-3      2.00   1.2e-5
q0 (-1.2, .8, -.4), qd0 (2, 0, -1)     1.2e-3      5.8e-4      2.00   1.1e-6
q0 (1, 1, 1), at rest (fast fall)      2.1e-2      1.0e-2      1.99   2.0e-4
q0 0, qd0 (1, 1, 1)                    5.2e-3      2.6e-3      2.00   6.5e-6
q0 (-pi/2, .2, -.3), qd0 (0, 1.5, -2)  3.5e-4      1.7e-4      2.00   3.5e-7
l (.6, 1.1, .4), m (2, .8, .5)         1.0e-2      5.1e-3      1.99   4.1e-5
tau (3, -1, .5) from hanging rest      3.3e-4      1.6e-4      2.00   2.3e-7
tau (20, 8, 2), qd0 (.5, 0, 0)         1.7e-3      8.4e-4      2.00   2.2e-7
====================================  ==========  ==========  =====  ===========

The error halves exactly when h halves, and the Richardson extrapolation 2 q_h - q_2h (which
cancels the O(h) term) lands 1-4 orders of magnitude closer still: the whole discrepancy is
pymunk's integration error. A wrong model (a missing M23, a wrong Coriolis sign, a gravity off
by a factor) would leave an h-independent floor, the ratio would drop towards 1 and the
extrapolated error would not shrink. The assertions are therefore

* raw error at h = 1e-4 below 2e-2 rad (measured at most 1.0e-2, the fast-falling case),
* error ratio e(2h) / e(h) in [1.9, 2.1] (first-order convergence to the model),
* Richardson-extrapolated error below 1e-3 rad (measured at most 2.0e-4).

Runtime: about 0.15 s per scenario.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ikgym.envs.pymunk_arm import PymunkPlanarArm
from ikgym.robots import PlanarArm

T_END, N_SAMPLES = 1.0, 20
SAMPLE_DT = T_END / N_SAMPLES
TIMES = SAMPLE_DT * np.arange(1, N_SAMPLES + 1)
H_FINE = 1e-4  # pymunk step; the coarse run uses 2 * H_FINE

RAW_TOL = 2e-2  # rad, pymunk at h = 1e-4 vs the model
RATIO_RANGE = (1.9, 2.1)  # first-order convergence
RICHARDSON_TOL = 1e-3  # rad, 2 q_h - q_2h vs the model

UNIT = ((1.0, 1.0, 1.0), (1.0, 1.0, 1.0))
UNEVEN = ((0.6, 1.1, 0.4), (2.0, 0.8, 0.5))

PASSIVE = {
    "bent-spinning": (UNIT, (0.3, 0.5, 0.7), (0.5, -1.0, 1.5)),
    "negative-angles": (UNIT, (-1.2, 0.8, -0.4), (2.0, 0.0, -1.0)),
    "fast-fall-from-rest": (UNIT, (1.0, 1.0, 1.0), (0.0, 0.0, 0.0)),
    "horizontal-spinning": (UNIT, (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)),
    "hanging-kicked": (UNIT, (-np.pi / 2, 0.2, -0.3), (0.0, 1.5, -2.0)),
    "uneven-links": (UNEVEN, (0.4, -0.9, 1.3), (-0.7, 1.2, 0.4)),
}
DRIVEN = {
    "hanging-torque": (UNIT, (-np.pi / 2, 0.0, 0.0), (0.0, 0.0, 0.0), (3.0, -1.0, 0.5)),
    "strong-torque": (UNIT, (0.2, 0.3, -0.1), (0.5, 0.0, 0.0), (20.0, 8.0, 2.0)),
}


def model_trajectory(robot: PlanarArm, q0, qd0, tau) -> np.ndarray:
    """q at TIMES from q'' = robot.acceleration(q, q', tau), DOP853, rtol = atol = 1e-10."""
    n = robot.n

    def rhs(_t, x):
        return np.concatenate([x[n:], robot.acceleration(x[:n], x[n:], tau)])

    sol = solve_ivp(rhs, (0.0, T_END), np.concatenate([q0, qd0]), method="DOP853",
                    rtol=1e-10, atol=1e-10, t_eval=TIMES)
    assert sol.success, sol.message
    return sol.y[:n].T


def pymunk_trajectory(lengths, masses, q0, qd0, tau, h) -> np.ndarray:
    """q at TIMES from pymunk with integrator step h."""
    arm = PymunkPlanarArm(lengths, masses, q0=q0, qd0=qd0, substeps=round(SAMPLE_DT / h))
    out = []
    for _ in TIMES:
        arm.step(SAMPLE_DT, tau)
        out.append(arm.q)
    return np.array(out)


def check_against_model(params, q0, qd0, tau):
    lengths, masses = params
    robot = PlanarArm(lengths, masses)
    q_model = model_trajectory(robot, np.asarray(q0), np.asarray(qd0),
                               np.zeros(3) if tau is None else np.asarray(tau))
    q_coarse = pymunk_trajectory(lengths, masses, q0, qd0, tau, 2 * H_FINE)
    q_fine = pymunk_trajectory(lengths, masses, q0, qd0, tau, H_FINE)
    err_coarse = np.abs(q_coarse - q_model).max()
    err_fine = np.abs(q_fine - q_model).max()
    err_richardson = np.abs(2 * q_fine - q_coarse - q_model).max()
    report = (f"max|dq|: h=2e-4 {err_coarse:.2e}, h=1e-4 {err_fine:.2e}, "
              f"Richardson {err_richardson:.2e}")
    assert err_fine < RAW_TOL, report
    assert RATIO_RANGE[0] < err_coarse / err_fine < RATIO_RANGE[1], report
    assert err_richardson < RICHARDSON_TOL, report


@pytest.mark.parametrize("params, q0, qd0", PASSIVE.values(), ids=PASSIVE.keys())
def test_passive_swing_matches_model(params, q0, qd0):
    check_against_model(params, q0, qd0, None)


@pytest.mark.parametrize("params, q0, qd0, tau", DRIVEN.values(), ids=DRIVEN.keys())
def test_constant_torque_matches_model(params, q0, qd0, tau):
    check_against_model(params, q0, qd0, tau)


@pytest.mark.parametrize(
    "lengths, masses, q0",
    [
        ((1.0, 0.7), (1.0, 2.0), (0.4, 0.9)),
        ((1.0, 1.0, 1.0), (1.0, 1.0, 1.0), (0.3, 0.5, 0.7)),
        ((0.4, 0.9, 0.3, 1.1), (1.2, 0.5, 2.0, 0.8), (0.2, -0.6, 1.0, 0.5)),
    ],
)
def test_gravity_torque_holds_arm_still(lengths, masses, q0):
    """Gamma = D(q0) is the holding torque: sign of D, units of g and the torque mapping.

    Measured after 0.5 s held: |q - q0| <= 9e-9 rad, |q'| <= 8e-8 rad/s (the residue of
    pymunk's iterative joint solver, largest for 4 links); with -D(q0) the arm moves ~1.6 rad.
    """
    tau = PlanarArm(lengths, masses).gravity(q0)
    arm = PymunkPlanarArm(lengths, masses, q0=q0, substeps=100)
    arm.step(0.5, tau)
    assert np.abs(arm.q - np.asarray(q0)).max() < 1e-6
    assert np.abs(arm.qd).max() < 1e-6
    arm.step(0.1)  # released, it falls
    assert np.abs(arm.q - np.asarray(q0)).max() > 1e-3


def test_initial_state_round_trip():
    q0, qd0 = (0.3, -2.5, 4.0), (0.5, -1.0, 1.5)
    arm = PymunkPlanarArm(*UNEVEN, q0=q0, qd0=qd0)
    np.testing.assert_allclose(arm.q, q0, atol=1e-12)
    np.testing.assert_allclose(arm.qd, qd0, atol=1e-12)
    # the tip of the last body sits at the model's end-effector position
    tip = arm.bodies[-1].local_to_world((0.5 * UNEVEN[0][-1], 0.0))
    np.testing.assert_allclose(tuple(tip), PlanarArm(*UNEVEN).forward(q0), atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"lengths": (1.0, -1.0), "masses": (1.0, 1.0)}, "lengths"),
        ({"lengths": (1.0,), "masses": (1.0,)}, "lengths"),
        ({"lengths": (1.0, 1.0), "masses": (1.0, 0.0)}, "masses"),
        ({"lengths": (1.0, 1.0), "masses": (1.0,)}, "masses"),
        ({"lengths": (1.0, 1.0), "masses": (1.0, 1.0), "q0": (0.0, np.nan)}, "q0"),
        ({"lengths": (1.0, 1.0), "masses": (1.0, 1.0), "qd0": (0.0, 0.0, 0.0)}, "qd0"),
        ({"lengths": (1.0, 1.0), "masses": (1.0, 1.0), "substeps": 0}, "substeps"),
    ],
)
def test_pymunk_arm_bad_input(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        PymunkPlanarArm(**kwargs)


def test_pymunk_arm_bad_step_input():
    arm = PymunkPlanarArm(*UNIT)
    with pytest.raises(ValueError, match=r"^torques\b"):
        arm.step(0.01, (1.0, 2.0))
    with pytest.raises(ValueError, match=r"^dt\b"):
        arm.step(0.0)
