"""The single env's step (ArmCore.step_one, read off the kernel's output row as scalars) equals
the batched step's row 0 (ArmCore.step, the vector envs' bookkeeping) bit for bit."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ikgym.envs import KinematicEnv
from ikgym.envs.core import legs_done, row_info, row_step

P3R, PUMA = "ikgym/Planar3R-v0", "ikgym/Puma560-v0"
P3R_DYN, PUMA_DYN = "ikgym/Planar3R-Dynamics-v0", "ikgym/Puma560-Dynamics-v0"


def assert_same_step(one, batched):
    (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) = one, batched
    np.testing.assert_array_equal(o1, o2)
    assert (r1, te1, tr1) == (r2, te2, tr2)
    assert type(r1) is float and type(te1) is bool and type(tr1) is bool
    assert_same_info(i1, i2)


def assert_same_info(i1, i2):
    assert i1.keys() == i2.keys()
    for key, value in i2.items():
        if key == "q":
            np.testing.assert_array_equal(i1[key], value)
        else:
            assert i1[key] == value and type(i1[key]) is type(value), key


@pytest.mark.parametrize(("env_id", "kwargs", "end"), [
    (P3R, {"task": "cycle", "cycles": 2, "segment_time": 0.3}, "truncated"),
    (P3R, {"task": "reach", "duration": 1.0, "random_target": True}, "truncated"),
    (PUMA, {"task": "cycle", "cycles": 2, "segment_time": 0.2, "inverse": "dls"}, "truncated"),
    (PUMA, {"task": "reach", "duration": 0.5, "residual_mode": "episode"}, "truncated"),
    (P3R_DYN, {"task": "cycle", "cycles": 2, "segment_time": 0.1, "inverse": "dc"},
     "truncated"),
    (PUMA_DYN, {"task": "hold", "duration": 0.3}, "truncated"),
    # rows the kernel cannot finish, redone in numpy: driven into the stretched arm, a huge gain
    (P3R, {"task": "reach", "inverse": "pinv", "target": (3.0, 0.0), "gamma": 5.0}, "singular"),
    (P3R, {"task": "reach", "gamma": 1e6}, "diverged"),
])
def test_single_step_equals_the_batched_row(env_id, kwargs, end):
    """Two envs from one seed under the same actions to the end of the episode (cycle
    closures, truncation, a singular or diverged row): one steps through step_one, the other
    through the N-row step; observations, rewards, flags, info and state are equal."""
    one, batched = gym.make(env_id, **kwargs).unwrapped, gym.make(env_id, **kwargs).unwrapped
    assert one.core.engine == "numba"
    one.reset(seed=4), batched.reset(seed=4)
    rng = np.random.default_rng(5)
    closures, scale = 0, 1.0 if end == "truncated" else 0.0
    for _ in range(400):
        a = scale * rng.uniform(-1, 1, (1,) + one.action_space.shape)
        first = one.core.step_one(a.copy())
        assert_same_step(first, row_step(batched.core.step(a.copy())))
        for key in ("q", "qd", "t", "y", "cycle", "cycle_start_q"):
            np.testing.assert_array_equal(getattr(one.core, key), getattr(batched.core, key))
        closures += "closure_error" in first[4]
        if first[2] or first[3]:
            break
    assert first[3] if end == "truncated" else (first[2] and end in first[4])
    assert closures == (kwargs["cycles"] if kwargs["task"] == "cycle" else 0)


@given(st.floats(0.0, 1e6), st.floats(1e-3, 1e3))
def test_legs_done_counts_as_the_batched_finish(t, segment_time):
    assert legs_done(t, segment_time) == int(np.round(np.array([t]) / segment_time,
                                                      9).astype(int)[0])


def test_a_count_beyond_the_floats_is_no_leg():
    assert legs_done(0.05, 1e-310) == 0  # numpy's cast of inf gives a negative count: no leg


@pytest.mark.parametrize("action", [
    np.array([np.nan, 0.0, 0.0], np.float32), np.array([0.0, np.inf, 0.0]),
    np.array([1e308, 1e308, 0.0]), [0.0, 0.0, float("nan")],
])
def test_non_finite_or_overflowing_actions(action):
    """The cheap finiteness test (a sum) hands NaN and inf to the full check; finite entries
    whose sum overflows still step."""
    env = KinematicEnv("planar3r", "pinv")
    env.reset(seed=0)
    if np.all(np.isfinite(action)):
        obs = env.step(action)[0]  # clipped to the box (by the kernel), as any finite action
        assert np.all(np.isfinite(obs))
    else:
        with pytest.raises(ValueError, match="action must be finite"):
            env.step(action)


def test_path_observation_equals_the_clipped_concatenation():
    """PathObservation keeps each path's clipped features and appends them to the env's own
    (already clipped) observation: the same as clipping (obs[keep], features) every step."""
    from ikgym.benchmarks.paths.path_env import make_path_env

    env = make_path_env("planar3r", cycles=1)
    inner = env.unwrapped
    obs, _ = env.reset(seed=0)
    paths = [inner.current] + list(inner.sampler.sample(np.random.default_rng(3), 2))
    rng = np.random.default_rng(4)
    for k in range(12):
        inner.current = paths[k % 3]
        raw = inner.step(rng.uniform(-1, 1, inner.action_space.shape))[0]
        expected = np.clip(np.concatenate([raw[env.keep], inner.current.features()]),
                           *env.bounds)
        np.testing.assert_array_equal(env.observation(raw), expected)


@pytest.mark.parametrize(("env_id", "kwargs"), [
    (P3R, {"task": "reach", "random_target": True}), (PUMA, {"task": "cycle"}),
    (P3R_DYN, {"inverse": "dc"}), (PUMA_DYN, {"inverse": "pinv", "task": "reach"}),
])
def test_a_reset_from_a_known_start_gives_the_full_info(env_id, kwargs):
    """The start's check and delta are kept per q0: the reset's info equals info() computed in
    full at the start, on the first and on later resets, and a new q0 is checked afresh."""
    env = gym.make(env_id, **kwargs).unwrapped
    zero = np.zeros((1, env.action_space.shape[0]))
    for k in range(3):
        options = {"q0": env.core.q[0] + 0.01} if k == 2 else None
        _, info = env.reset(seed=k, options=options)
        assert info.pop("engine") == env.core.engine  # the reset's own key: the episode's engine
        assert_same_info(info, row_info(env.core.info(zero)))
    assert len(env.core._starts) == 2


def test_a_singular_start_is_refused_on_every_reset():
    env = KinematicEnv("planar3r", "pinv")
    for _ in range(2):
        with pytest.raises(ValueError, match="singular configuration"):
            env.reset(options={"q0": [0.5, 0.0, 0.0]})
    assert not env.core._starts
