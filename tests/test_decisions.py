"""The batched path decisions: rows of one vector env equal decision_env's single episodes."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.vec_env import VecCheckNan  # noqa: E402

from ikgym.benchmarks.paths.chart import RESIDUAL_BOX
from ikgym.benchmarks.paths.closed import PathSampler
from ikgym.benchmarks.rl.decisions import DecisionVecEnv
from ikgym.benchmarks.rl.generalize import base_map, decision_env, decision_envs


@pytest.fixture(scope="module")
def made():
    ritz = base_map("planar3r", "linear")
    sampler = PathSampler("planar3r", ritz)
    return ritz, sampler, decision_envs("planar3r", ritz, sampler, 6,
                                        kappa=RESIDUAL_BOX["planar3r"])


def test_each_rows_reward_is_decision_envs_to_1e12(made):
    ritz, sampler, venv = made
    assert isinstance(venv, DecisionVecEnv) and venv.num_envs == 6
    single = decision_env("planar3r", ritz, sampler, kappa=RESIDUAL_BOX["planar3r"])
    venv.seed(3)
    obs = venv.reset()
    assert {p.family for p in venv.paths} == {"triangle", "ellipse"}  # two groups, two envs
    z = np.random.default_rng(1).uniform(-1, 1, (6, venv.action_space.shape[0]))
    z[0] = 0.0  # the Ritz map itself
    z[1] = 1.7  # outside the box: clipped as ChartAction clips it
    paths = list(venv.paths)
    returns, _, _ = venv.decide(z.astype(np.float32))  # float64, before SB3's float32 buffer
    venv.step_async(z.astype(np.float32))
    _, rewards, dones, infos = venv.step_wait()
    assert dones.all() and rewards.dtype == np.float32
    np.testing.assert_array_equal(rewards, returns.astype(np.float32))
    for i, path in enumerate(paths):
        o, _ = single.reset(options={"path": path})
        np.testing.assert_allclose(obs[i], o, rtol=0, atol=1e-12)
        last, r, terminated, _, info = single.step(z[i].astype(np.float32))
        assert terminated and info["env_steps"] == infos[i]["env_steps"]
        np.testing.assert_allclose(returns[i], r, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(infos[i]["terminal_observation"], last, rtol=0, atol=1e-12)


def test_the_decision_env_passes_sb3s_checker_and_the_vec_env_steps_finite(made):
    ritz, sampler, venv = made
    check_env(decision_env("planar3r", ritz, sampler, kappa=RESIDUAL_BOX["planar3r"]))
    checked = VecCheckNan(venv, raise_exception=True)
    checked.seed(0)
    obs = checked.reset()
    assert obs.shape == (6, *venv.observation_space.shape) and venv.observation_space.contains(
        obs[0])
    for _ in range(2):
        obs, rewards, dones, _ = checked.step(
            np.stack([venv.action_space.sample() for _ in range(6)]))
        assert np.all(rewards <= 0) and dones.all()


def test_the_same_seed_draws_the_same_paths(made):
    _, _, venv = made
    venv.seed(11)
    venv.reset()
    first = list(venv.paths)
    venv.seed(11)
    venv.reset()
    assert venv.paths == first


def test_n_envs_is_bounded():
    with pytest.raises(ValueError, match="n_envs"):
        decision_envs("planar3r", base_map("planar3r", "linear"), None, 0,
                      kappa=RESIDUAL_BOX["planar3r"])


def test_train_paths_runs_its_decisions_in_batches(tmp_path):
    from ikgym.benchmarks.rl.generalize import train_path_agent

    card, _ = train_path_agent("planar3r", "ppo", 0, decisions=64, out=tmp_path, evals=1,
                               save=False, validation=2, n_envs=4)
    assert card["n_envs"] == 4 and card["decisions"] == 64
    assert card["hyperparameters"]["n_steps"] == 64  # decisions per update, as with one row
    assert card["env_steps"] == 64 * 60
    for kwargs, match in (({"n_envs": 3}, "divide n_steps"),
                          ({"n_envs": 2, "basis": "blend"}, "decides every step"),
                          ({"n_envs": 0}, "n_envs")):
        with pytest.raises(ValueError, match=match):
            train_path_agent("planar3r", "ppo", 0, decisions=64, out=tmp_path, save=False,
                             **kwargs)


def test_the_metric_reward_is_the_heldout_tests_score_of_each_rows_z():
    """reward="metric": row i earns what ``ikgym heldout`` scores its z by (score_rows of a
    chart method, one single env per path): the floor where the test counts a failure, else
    -w L T of the unit's leakage L."""
    from dataclasses import replace

    from ikgym.benchmarks.protocol.endpoints import failed
    from ikgym.benchmarks.rl import heldout as H
    from ikgym.benchmarks.rl.generalize import RETURN_FLOOR

    ritz = base_map("planar3r", "linear")
    venv = decision_envs("planar3r", ritz, PathSampler("planar3r", ritz), 6,
                         kappa=RESIDUAL_BOX["planar3r"], reward="metric")
    venv.seed(3)
    starts = venv.reset()
    z = np.random.default_rng(1).uniform(-1, 1, (6, venv.action_space.shape[0]))
    z[0] = 0.0
    rewards, last, infos = venv.decide(z)
    np.testing.assert_array_equal(last, starts)  # the decision's start: nothing bootstraps
    method = H.HeldoutMethod("z", "chart", ritz=ritz.to_dict(),
                             kappa=RESIDUAL_BOX["planar3r"])
    units = [H.score_rows("planar3r", replace(method, z=(tuple(zi),)), [p.to_dict()],
                          H.CYCLES, [0])[0] for zi, p in zip(z, venv.paths, strict=True)]
    fails = [failed(u) for u in units]
    assert any(fails) and not all(fails)  # both branches of the score are exercised
    for r, u, info in zip(rewards, units, infos, strict=True):
        assert info["failed"] == failed(u)
        want = RETURN_FLOOR if failed(u) else max(
            -venv.w_leakage * u["leakage"] * venv.period, RETURN_FLOOR)
        assert r == pytest.approx(want, rel=1e-9, abs=1e-12)
    with pytest.raises(ValueError, match="reward must be one of return, metric"):
        decision_envs("planar3r", ritz, None, 2, kappa=RESIDUAL_BOX["planar3r"], reward="x")


def test_train_paths_with_the_metric_reward_records_it(tmp_path):
    from ikgym.benchmarks.rl.generalize import read_agent, train_path_agent

    card, folder = train_path_agent("planar3r", "ppo", 0, decisions=64, out=tmp_path, evals=1,
                                    validation=4, n_envs=4, reward="metric")
    assert card["reward"] == "metric" and card["train_dt"] == 0.05
    assert card["env_steps"] == 64 * 3 * 120  # K = 3 cycles of 6 s at the test's 0.05 s
    assert len(card["learning_curve"]) == 1 and card["learning_curve"][0][1] <= 0
    assert read_agent(folder).card["reward"] == "metric"
    with pytest.raises(ValueError, match="decides every step"):
        train_path_agent("planar3r", "ppo", 0, decisions=64, out=tmp_path, save=False,
                         basis="blend", reward="metric")
    with pytest.raises(ValueError, match="unknown reward"):
        train_path_agent("planar3r", "ppo", 0, decisions=64, out=tmp_path, save=False,
                         reward="returns")


@pytest.mark.parametrize("rows", ["0", "1025"])
def test_train_paths_bounds_n_envs_before_training(tmp_path, capsys, rows):
    from ikgym.benchmarks.cli import main

    with pytest.raises(SystemExit) as exit_:
        main(["train-paths", "--out", str(tmp_path), "--n-envs", rows])
    assert exit_.value.code == 2 and "--n-envs" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
