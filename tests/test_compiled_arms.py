"""The PUMA's compiled dynamics and the compiled URDF arms inside the envs, against numpy."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import ikgym.envs  # noqa: F401  (registers the ids)
from ikgym.robots import Puma560
from ikgym.robots.compiled import puma_dynamics

#: the printed model's coefficients, as the kernel takes them
PRINTED = Puma560().compiled_model()[1][0]

angles = st.lists(st.floats(-np.pi, np.pi), min_size=4, max_size=4)
rates = st.lists(st.floats(-8.0, 8.0), min_size=4, max_size=4)


@given(angles, rates)
def test_puma_dynamics_equals_the_numpy_model(q, qd):
    q, qd = np.array(q), np.array(qd)
    y, J, M, Jdq, bias = np.empty(3), np.empty((3, 4)), np.empty((4, 4)), np.empty(3), np.empty(4)
    puma_dynamics(q, qd, PRINTED, y, J, M, Jdq, bias, np.empty(64))
    ref = Puma560().terms(q, qd)
    for got, want, name in ((y, ref.y, "y"), (J, ref.J, "J"), (M, ref.M, "M"),
                            (Jdq, ref.Jdot_qd, "J'q'"), (bias, ref.bias, "bias")):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * max(1.0, np.abs(want).max()),
                                   err_msg=name)


def test_puma_dynamics_against_finite_differences():
    """Independently of the numpy model's derivatives: J'q' is d/dt J along q', and the
    Coriolis vector is the Lagrangian one, C q' = M' q' - 1/2 d/dq (q'^T M q'), from
    differences of M."""
    rng = np.random.default_rng(4)
    puma, h, eye = Puma560(), 1e-6, np.eye(4)
    for q, qd in zip(rng.uniform(-2, 2, (5, 4)), rng.normal(size=(5, 4)) * 3, strict=True):
        y, J, M, Jdq, bias = (np.empty(3), np.empty((3, 4)), np.empty((4, 4)), np.empty(3),
                              np.empty(4))
        puma_dynamics(q, qd, PRINTED, y, J, M, Jdq, bias, np.empty(64))
        fd = (puma.jacobian(q + h * qd) - puma.jacobian(q - h * qd)) / (2 * h) @ qd
        np.testing.assert_allclose(Jdq, fd, atol=1e-7)
        Mdot = (puma.inertia(q + h * qd) - puma.inertia(q - h * qd)) / (2 * h)
        grad = [(qd @ puma.inertia(q + h * e) @ qd - qd @ puma.inertia(q - h * e) @ qd)
                / (2 * h) for e in eye]
        np.testing.assert_allclose(bias - puma.gravity(q), Mdot @ qd - 0.5 * np.array(grad),
                                   atol=1e-7)


CASES = [
    ("ikgym/Puma560-Dynamics-v0", {}),
    ("ikgym/Puma560-Dynamics-v0", {"inverse": "dc"}),
    ("ikgym/Panda-v0", {}),
    ("ikgym/Panda-v0", {"inverse": "pinv", "robot_task": "position"}),
    ("ikgym/Panda-Dynamics-v0", {}),
    ("ikgym/Panda-Dynamics-v0", {"inverse": "dc", "robot_task": "position"}),
]


@pytest.mark.parametrize(("env_id", "kwargs"), CASES)
def test_env_steps_compiled_and_equal_the_numpy_path(env_id, kwargs):
    """Rows of the compiled step equal the numpy path's to 1e-12 over a short episode (random
    actions; the state copied over after each step, as in test_vector_envs)."""
    if env_id.startswith("ikgym/Panda"):
        pytest.importorskip("pinocchio")
    fast = gym.make(env_id, **kwargs).unwrapped
    slow = gym.make(env_id, kernel="numpy", **kwargs).unwrapped
    assert fast.core._kernel and not slow.core._kernel  # compiled, no silent numpy fallback
    (o1, _), (o2, _) = fast.reset(seed=3), slow.reset(seed=3)
    np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(8):
        a = rng.uniform(-1, 1, fast.action_space.shape)
        (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) = fast.step(a), slow.step(a)
        np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-12)
        np.testing.assert_allclose(r1, r2, rtol=0, atol=1e-12)
        np.testing.assert_allclose(i1["leakage"], i2["leakage"], rtol=1e-11, atol=1e-12)
        assert (te1, tr1) == (te2, tr2)
        if te1 or tr1:
            break
        for key in ("q", "qd", "t"):
            setattr(slow.core, key, getattr(fast.core, key).copy())
