"""The controller's torque from the compiled kernel (``dynamic_step``'s torque_only mode), which
the pymunk and MuJoCo backends integrate themselves: equal to the numpy controller, the same
steps, and the numpy path's reason where the kernel cannot finish."""

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ikgym.envs  # noqa: F401  (registers the ids)

P3R_DYN = "ikgym/Planar3R-Dynamics-v0"
INVERSES = [{"inverse": "ej"}, {"inverse": "pinv"}, {"inverse": "dc"}, {"inverse": "dls"},
            {"inverse": "blend", "blend": ("dc", "ej")}]


def pymunk_core(**kwargs):
    env = gym.make(P3R_DYN, backend="pymunk", task="hold", **kwargs).unwrapped
    env.reset(seed=0)
    return env.core


@pytest.fixture(scope="module")
def cores():
    return [pymunk_core(**kw) for kw in INVERSES]


def numpy_torque(core, t, q, qd, a):
    singular: dict = {}
    tau = core.torque(t, q, qd, a, singular, core.robot.terms(q, qd))  # terms: numpy path
    return tau, singular


@settings(max_examples=60, deadline=None)
@given(q=st.lists(st.floats(0.1, 1.4), min_size=3, max_size=3),
       qd=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
       t=st.floats(0.0, 10.0), a=st.floats(-1.0, 1.0))
def test_the_compiled_torque_equals_the_numpy_controller(cores, q, qd, t, a):
    for core in cores:
        q_, qd_ = np.array([q]), np.array([qd])
        action = np.full((1, core.inverse.action_dim), a)
        compiled = core._compiled_torque(np.array([t]), q_, qd_, action)
        assert compiled is not None, core.inverse.name
        expected, singular = numpy_torque(core, np.array([t]), q_, qd_, action)
        assert not singular
        np.testing.assert_allclose(compiled, expected, rtol=1e-10,
                                   atol=1e-10 * max(1.0, np.abs(expected).max()))


def engines_agree(env_id: str, steps: int, **kwargs) -> None:
    """``steps`` random-action steps of ``env_id`` on each engine: equal to 1e-12."""
    runs = {}
    for kernel in ("numba", "numpy"):
        env = gym.make(env_id, kernel=kernel, **kwargs).unwrapped
        assert env.core.engine == kernel
        env.reset(seed=1)
        rng = np.random.default_rng(3)
        runs[kernel] = np.array([env.step(rng.uniform(-1, 1, env.action_space.shape))[0]
                                 for _ in range(steps)])
    np.testing.assert_allclose(runs["numba"], runs["numpy"], rtol=0, atol=1e-12)


def test_the_pymunk_backend_runs_the_compiled_controller_step_for_step():
    engines_agree(P3R_DYN, 5, backend="pymunk", task="hold")


def test_a_singular_state_leaves_the_torque_to_the_numpy_path_and_its_reason():
    core = pymunk_core(inverse="pinv")
    q, qd, t, a = np.array([[0.5, 0.0, 0.0]]), np.zeros((1, 3)), np.zeros(1), np.zeros((1, 3))
    assert core._compiled_torque(t, q, qd, a) is None  # the stretched arm: J is singular
    singular: dict = {}
    core.torque(t, q, qd, a, singular)
    assert "singular" in singular[0]


def test_the_mujoco_backend_runs_the_compiled_controller():
    pytest.importorskip("mujoco")
    pytest.importorskip("pinocchio")
    engines_agree("ikgym/Panda-Dynamics-v0", 8, backend="mujoco")
