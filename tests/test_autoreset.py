"""Gymnasium's three autoreset modes on the native vector envs, checked against Gymnasium's own
SyncVectorEnv over the single envs (the reference implementation of each mode)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import ikgym.envs  # noqa: F401 (registers the ids)
from ikgym.envs import KinematicVectorEnv

N, STEPS = 3, 14
KWARGS = {"inverse": "ej", "task": "reach", "duration": 0.2, "random_target": True}


def _pair(mode):
    native = KinematicVectorEnv(N, "planar3r", autoreset_mode=mode, **KWARGS)
    reference = SyncVectorEnv([lambda: gym.make("ikgym/Planar3R-v0", **KWARGS)] * N,
                              autoreset_mode=mode)
    return native, reference


def _same(a, b):
    np.testing.assert_allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float),
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("mode", list(AutoresetMode))
def test_mode_matches_gymnasium_sync_vector_env(mode):
    native, reference = _pair(mode)
    assert native.metadata["autoreset_mode"] == mode == reference.metadata["autoreset_mode"]
    assert set(native.metadata["autoreset_modes"]) == set(AutoresetMode)
    rng = np.random.default_rng(1)
    _same(native.reset(seed=5)[0], reference.reset(seed=5)[0])
    ended = 0
    for _ in range(STEPS):
        a = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
        out, ref = native.step(a), reference.step(a)
        for x, y in zip(out[:4], ref[:4], strict=True):
            _same(x, y)
        done = out[2] | out[3]
        ended += int(done.sum())
        if mode == AutoresetMode.SAME_STEP and done.any():
            info, ref_info = out[4], ref[4]
            np.testing.assert_array_equal(info["_final_obs"], ref_info["_final_obs"])
            for i in np.flatnonzero(done):
                _same(info["final_obs"][i], ref_info["final_obs"][i])
            _same(info["final_info"]["task_error"][done],
                  ref_info["final_info"]["task_error"][done])
        if mode == AutoresetMode.DISABLED and done.any():
            with pytest.raises(ValueError, match="reset_mask"):
                native.step(a)
            mask = done.copy()
            _same(native.reset(options={"reset_mask": mask})[0],
                  reference.reset(options={"reset_mask": mask})[0])
    assert ended >= N  # every row ended at least once


def test_reset_mask_resets_only_the_masked_rows():
    env = KinematicVectorEnv(N, "planar3r", **KWARGS)
    env.reset(seed=0)
    env.step(np.full(env.action_space.shape, 0.3))
    q = env.core.q.copy()
    mask = np.array([False, True, False])
    env.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(env.core.q[~mask], q[~mask])
    assert env.core.t[1] == 0 and env.core.t[0] > 0
    for bad in (np.zeros(N, dtype=bool), np.ones(N), [True] * N, np.ones(N + 1, dtype=bool)):
        with pytest.raises(ValueError, match="reset_mask"):
            env.reset(options={"reset_mask": bad})


def test_unknown_mode_is_one_clear_error():
    with pytest.raises(ValueError, match="autoreset_mode"):
        KinematicVectorEnv(2, "planar3r", autoreset_mode="sometimes")
