"""ikgym/Panda-v0 and ikgym/Panda-Dynamics-v0: checker-clean, the paper's scenarios on the Panda."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import ikgym.envs  # noqa: F401  (registers the ids)
from ikgym.envs import PANDA_ENV_IDS, scenarios_panda
from ikgym.envs.tasks import REACH, robot_key

pytest.importorskip("pinocchio")
from ikgym.robots import panda  # noqa: E402


def test_scenario_data_is_what_it_says():
    for task, key in (("pose", "panda"), ("position", "panda-position")):
        arm = panda(task)
        assert robot_key(arm) == key
        q0, y_d = REACH[key]
        np.testing.assert_allclose(arm.forward(np.array(scenarios_panda.Q_TARGET)), y_d,
                                   atol=1e-12)  # reachable by construction
        assert arm.reaches(y_d) and not arm.reaches(np.array(y_d) * 10)
        lo, hi = arm.joint_limits
        for q in (q0, *scenarios_panda.CYCLE_Q, scenarios_panda.HOLD_Q_REF):
            assert np.all((lo < q) & (q < hi))
        box = scenarios_panda.fit_region(arm)
        assert np.all(lo <= box.lo) and np.all(np.array(box.hi) <= hi)


@pytest.mark.parametrize(("env_id", "kwargs"), [
    ("ikgym/Panda-v0", {}),
    ("ikgym/Panda-v0", {"robot_task": "position", "inverse": "dc", "task": "cycle"}),
    ("ikgym/Panda-Dynamics-v0", {"duration": 0.1}),
])
def test_checkers(env_id, kwargs):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    assert env_id in PANDA_ENV_IDS
    env = gym.make(env_id, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("inverse", ["ej", "dc", "pinv"])
def test_reach_converges_with_every_inverse(inverse):
    env = gym.make("ikgym/Panda-v0", inverse=inverse, duration=10.0)
    obs, info = env.reset(seed=0)
    assert info["task_error"] > 0.1
    while True:
        obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        if terminated or truncated:
            break
    assert not terminated and info["task_error"] < 0.01  # exp(-0.5 t) decay from 0.4
    if inverse == "dc":
        assert info["leakage"] < 1e-20


def test_dc_hold_keeps_the_hand_still_and_pinv_does_not():
    disp = {}
    for inverse in ("dc", "pinv"):
        env = gym.make("ikgym/Panda-Dynamics-v0", inverse=inverse, duration=0.3)
        env.reset(seed=0)
        while True:
            *_, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
            if terminated or truncated:
                break
        disp[inverse] = info["ee_displacement"]
    assert disp["dc"] < 1e-6 < 1e-3 < disp["pinv"]


def test_bench_rows_for_the_panda(tmp_path):
    from ikgym.benchmarks.bench import bench

    rows, meta = bench("panda", ["dc", "ej-ritz"], quick=True, out=tmp_path, workers=1,
                       cycles=1, progress=False)
    by = {r["method"]: r for r in rows}
    assert by["dc"]["leakage_mean"] < 1e-20 < by["ej-ritz"]["leakage_mean"]
    assert by["ej-ritz"]["repeatability_drift_K"] < 1e-6 < by["dc"]["repeatability_drift_K"]
    assert by["dc"]["hold_ee_displacement"] < 1e-5
    assert meta["ritz_maps"]["panda/ej-ritz"]["meta"]["region"]["lo"][3] == pytest.approx(
        -3 * np.pi / 4 - 0.5)
    assert (tmp_path / "panda" / "panda_ik_leakage.png").exists()
    assert not (tmp_path / "leaderboard.json").exists()  # the 3R/PUMA one is not replaced


def test_mujoco_backend_follows_the_analytic_model():
    pytest.importorskip("mujoco")
    from gymnasium.utils.env_checker import check_env

    runs = {}
    for backend in ("analytic", "mujoco"):
        env = gym.make("ikgym/Panda-Dynamics-v0", inverse="dc", backend=backend, duration=0.2)
        env.reset(seed=0)
        while True:
            *_, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
            if terminated or truncated:
                break
        runs[backend] = info
    assert runs["mujoco"]["ee_displacement"] < 1e-4  # DC: the hand stays (zero-order hold)
    np.testing.assert_allclose(runs["mujoco"]["q"], runs["analytic"]["q"], atol=1e-4)
    assert not np.allclose(runs["mujoco"]["q"], scenarios_panda.READY, atol=1e-3)  # it moved
    check_env(gym.make("ikgym/Panda-Dynamics-v0", backend="mujoco", duration=0.1).unwrapped)
    puma = gym.make("ikgym/Puma560-Dynamics-v0", inverse="dc", backend="mujoco").unwrapped
    assert puma.core.physics.urdf.endswith("puma560_akb.urdf")
