"""Singular and exploding states end the episode with a flag, alike in the numba and numpy
engines (the cases of the reliability issue: pinv near and at the stretched arm, ej near the
extended singular set, a huge gain)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

import ikgym.envs  # noqa: F401 (registers the ids)
from ikgym.envs.config import MAX_JOINT_STEP
from ikgym.inverses import CONDITION_FLOOR, conditioning
from ikgym.inverses import compiled as inv

KERNELS = ("numba", "numpy")


def episode(kernel, inverse="pinv", q0=None, steps=40, **kwargs):
    """(outcome, steps taken, q history) of a zero-action reach episode; outcome is "refused",
    "singular", "diverged" or "running"."""
    env = gym.make("ikgym/Planar3R-v0", inverse=inverse, kernel=kernel, q0=q0, task="reach",
                   **kwargs).unwrapped
    try:
        env.reset(seed=0)
    except ValueError as err:
        assert "singular" in str(err)
        return "refused", 0, []
    qs = [env.core.q[0].copy()]
    for k in range(steps):
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        qs.append(env.core.q[0].copy())
        for flag in ("singular", "diverged"):
            if info.get(flag):
                assert terminated
                return flag, k, qs
        assert not terminated
        if truncated:
            break
    return "running", k, qs


@pytest.mark.parametrize("inverse,q0", [("pinv", (0.5, 1e-7, 1e-7)), ("pinv", (0.5, 0.0, 0.0)),
                                        ("dc", (0.5, 0.0, 0.0))])
def test_start_at_or_near_the_stretched_arm_is_refused(inverse, q0):
    for kernel in KERNELS:
        assert episode(kernel, inverse, q0)[0] == "refused"


def test_huge_gain_diverges_in_the_first_step_alike():
    results = [episode(kernel, "ej", gamma=1e6) for kernel in KERNELS]
    for outcome, k, qs in results:
        assert outcome == "diverged" and k == 0
        assert np.abs(qs[-1]).max() < 10  # the row keeps its last finite state
    np.testing.assert_array_equal(results[0][2][-1], results[1][2][-1])


def _extended_singular_point():
    """A q where [J; Dh] of the default linear Ritz map is singular, and the direction out."""
    env = gym.make("ikgym/Planar3R-v0", inverse="ej", task="reach").unwrapped
    core, zero = env.core, np.zeros(env.core.inverse.action_dim)

    def extended(q):
        return core.inverse.conditioned(q, core.robot.jacobian(q), zero)[1]

    found = minimize(lambda q: np.linalg.det(extended(q)) ** 2, [0.6, 0.7, 3.0],
                     method="Nelder-Mead", options={"xatol": 1e-12, "fatol": 1e-32})
    return found.x, np.linalg.svd(extended(found.x))[2][-1]


def test_ej_next_to_the_extended_singular_set_ends_flagged_alike():
    q_s, u = _extended_singular_point()
    q0 = tuple(q_s + 1e-6 * u)
    results = [episode(kernel, "ej", q0, steps=200) for kernel in KERNELS]
    for outcome, _, qs in results:
        assert outcome in ("refused", "singular", "diverged")
        assert all(np.abs(q).max() < 10 for q in qs)  # never the 5556 rad of before
    assert results[0][:2] == results[1][:2]


def test_driven_into_the_stretched_arm_ends_singular_alike():
    target = (3.0, 0.0)  # the edge of the reach: the arm straightens on the way there
    results = [episode(kernel, "pinv", target=target, gamma=5.0, steps=400)
               for kernel in KERNELS]
    for outcome, _, qs in results:
        assert outcome == "singular"
        assert np.abs(np.diff(qs, axis=0)).max() <= MAX_JOINT_STEP
    assert results[0][:2] == results[1][:2]
    np.testing.assert_allclose(results[0][2], results[1][2], atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(-200, 200), st.booleans())
def test_compiled_conditioning_equals_numpy_and_ignores_scale(seed, log_scale, extended):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 7)), 0
    m = int(rng.integers(1, n))
    J, Dh = rng.normal(size=(m, n)), rng.normal(size=(n - m, n))
    if rng.random() < 0.3:  # a (near-)singular one
        J[-1] = J[0] * rng.normal() + 1e-9 * rng.normal(size=n)
    A = np.vstack([J, Dh]) if extended else J
    expected = conditioning(A)
    got = inv.conditioning(J, Dh, extended, inv.work(n))
    assert got == pytest.approx(float(expected), rel=1e-9, abs=1e-15)
    scale = 2.0 ** (log_scale / 20)  # up to 2^10 either way, on one row: the test is unchanged
    row = np.ones((A.shape[0], 1))
    row[-1] = scale
    scaled = conditioning(row * A)
    assert scaled == pytest.approx(float(expected), rel=1e-9, abs=1e-15)
    assert (scaled >= CONDITION_FLOOR) == (expected >= CONDITION_FLOOR) or abs(
        expected - CONDITION_FLOOR) < 1e-20


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_factored_conditioning_equals_the_gram_test(seed):
    """The ratio the ej kernel reads off the pivots of its [J; Dh] solve equals numpy's Hadamard
    ratio; where it clears the floor by CLEAR_FACTOR, so does numpy's (the kernel's shortcut)."""
    from ikgym.envs.compiled import CLEAR_FACTOR

    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    A = rng.normal(size=(n, n)) * np.exp(rng.uniform(-5, 5, (n, 1)))  # rows of unequal scale
    if rng.random() < 0.4:  # a (near-)singular one
        A[-1] = A[0] * rng.normal() + 10.0 ** rng.uniform(-12, -3) * rng.normal(size=n)
    W = inv.work(n)
    X = np.empty((n, 1))
    if not inv.solve(A, np.ones((n, 1)), X, W[2]):
        return
    got, expected = inv.factored_conditioning(A, W[2]), float(conditioning(A))
    # the Gram form loses digits as the ratio falls (hence the kernel's shortcut above the floor
    # only): equal to 1e-6 where the ratio is 1e-9 or more, to 1e-15 absolutely below
    assert got == pytest.approx(expected, rel=1e-6 if expected >= 1e-9 else 0, abs=1e-15)
    if got >= CLEAR_FACTOR * CONDITION_FLOOR:
        assert expected >= CONDITION_FLOOR
