"""The env API is bounded like the CLI (issue 20): every size has a bound, conflicting or
mistyped arguments are one clear ValueError, and a callable reference must return numbers."""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
import pytest

import ikgym.envs  # noqa: F401  (registers the ids)
from ikgym.envs import KinematicEnv
from ikgym.envs.config import Scenario

BAD = [
    ({"cycles": 10**9, "task": "cycle"}, "cycles must be at most"),
    ({"substeps": 10**9}, "substeps must be at most"),
    ({"duration": 1e300}, "duration must be at most"),
    ({"segment_time": 1e300, "task": "cycle"}, "segment_time must be at most"),
    ({"segment_time": 1e-310, "task": "cycle"}, "shorter than one step \\(dt = 0.05 s\\)"),
    ({"q0": "0.5,0,0"}, "q0 must be numbers"),
    ({"q0": ["0.5", "0", "0"]}, "q0 must be numbers"),
    ({"target": [b"1", b"1"]}, "target must be numbers"),
    ({"scenario": Scenario(task="cycle"), "task": "reach"}, "conflicts with scenario.task"),
]


@pytest.mark.parametrize("kwargs, message", BAD)
def test_bad_env_arguments_are_one_quick_line(kwargs, message):
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=message) as info:
        gym.make("ikgym/Planar3R-v0", **kwargs)
    assert "\n" not in str(info.value) and time.perf_counter() - t0 < 10


@pytest.mark.parametrize("kwargs, message", [({"kp": "25"}, "kp"),
                                             ({"gamma0_gain": "1.0"}, "gamma0_gain"),
                                             ({"substeps": 10**9}, "substeps")])
def test_bad_dynamic_env_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make("ikgym/Planar3R-Dynamics-v0", **kwargs)


def test_num_envs_is_bounded():
    with pytest.raises(ValueError, match="num_envs must be at most"):
        gym.make_vec("ikgym/Planar3R-v0", num_envs=10**8,
                     vectorization_mode="vector_entry_point")


@pytest.mark.parametrize("env_id, robot", [("ikgym/Planar3R-v0", "puma560"),
                                           ("ikgym/Puma560-Dynamics-v0", "planar3r")])
def test_another_robot_under_an_id_is_refused(env_id, robot):
    with pytest.raises(ValueError, match=f"robot='{robot}' under an id of the"):
        gym.make(env_id, robot=robot)


def test_the_classes_still_take_any_robot():
    assert type(KinematicEnv("puma560").robot).__name__ == "Puma560"


def test_a_callable_reference_returning_nan_is_a_clear_error():
    env = KinematicEnv("planar3r", "pinv", task="reach")
    ref = env.reference

    class Bad:  # y_d(t) -> (y_d, y_d'), with the attributes a custom reference carries
        waypoints, segment_time, duration = ref.waypoints, ref.segment_time, ref.duration

        def __call__(self, t):
            return np.full(2, np.nan), np.zeros(2)

    bad = Bad()
    with pytest.raises(ValueError, match="non-finite y_d"):
        env.reset(seed=0, options={"reference": bad})
        env.step(np.zeros(env.action_space.shape, np.float32))
