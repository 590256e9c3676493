"""ikgym tune: an Optuna study over path agents, shared through its storage; bad storages."""

import json
import sqlite3
import time

import pytest

from ikgym.benchmarks.rl.generalize import discover, load_policy, read_agent, train_path_agent
from ikgym.benchmarks.rl.tune import open_study, tune

pytest.importorskip("optuna")
pytest.importorskip("stable_baselines3")

TINY = {"decisions": 16, "evals": 2, "validation": 2}


def test_a_tiny_study_runs_and_writes_its_best_setting(tmp_path):
    url = f"sqlite:///{tmp_path / 'tune.db'}"
    summary = tune("planar3r", "ppo", n_trials=2, storage=url, out=tmp_path, **TINY)
    assert summary["trials"] == 2 and summary["complete"] + summary["pruned"] == 2
    saved = json.loads((tmp_path / "planar3r-ppo-paths.json").read_text())
    assert saved["best_params"] == summary["best_params"] and "learning_rate" in saved[
        "best_params"]
    again = tune("planar3r", "ppo", n_trials=1, storage=url, out=tmp_path, **TINY)
    assert again["trials"] == 3  # the same study, continued from its storage
    with pytest.raises(ValueError, match="is a study of 'planar3r' / 'ppo'.*not 'planar3r' / "
                                         "'sac'"):
        open_study("planar3r-ppo-paths", url, "planar3r", "sac")
    with pytest.raises(ValueError, match="several workers need a storage"):
        tune("planar3r", "ppo", workers=2, out=tmp_path)


def test_a_locked_storage_is_a_clear_error(tmp_path):
    db = tmp_path / "locked.db"
    holder = sqlite3.connect(db)
    holder.execute("CREATE TABLE x (a)")
    holder.execute("BEGIN EXCLUSIVE")
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="is locked by another process"):
        open_study("s", f"sqlite:///{db}", "planar3r", "ppo")
    assert time.perf_counter() - t0 < 15
    holder.rollback()
    holder.close()


def test_a_path_agent_round_trips_through_safetensors(tmp_path):
    card, folder = train_path_agent("planar3r", "sac", 0, decisions=16, out=tmp_path,
                                    hyperparams={"learning_starts": 8, "batch_size": 8},
                                    evals=1, validation=2)
    assert (folder / "policy.safetensors").is_file() and card["learning_curve"]
    (agent,) = discover(tmp_path, "planar3r")
    model = load_policy(agent.folder, agent.card_text)
    assert model.observation_space.shape == (22,)
    assert discover(tmp_path, "puma560") == []
    from ikgym.benchmarks.rl.heldout import agent_methods

    (method,) = agent_methods(tmp_path, "planar3r")  # the guard is the protocol's, not a row
    assert (method.name, method.group, method.kind) == ("sac-linear-s0", "sac-linear", "agent")
    assert card["kappa"] == 4.0 and model.action_space.shape == (2,)  # the well-posed chart
    data = bytearray((folder / "policy.safetensors").read_bytes())
    data[-1] ^= 1
    (folder / "policy.safetensors").write_bytes(bytes(data))
    with pytest.raises(ValueError, match="does not match its card"):
        read_agent(folder)
    with pytest.warns(UserWarning, match="skipping path agent"):
        assert discover(tmp_path, "planar3r") == []


def test_path_agent_hyperparameters_are_yaml_per_env_id_and_mode():
    from ikgym.benchmarks.rl.generalize import BASES, leakage_weight, path_hyperparameters

    for robot in ("planar3r", "puma560"):
        for algo in ("ppo", "sac"):
            for basis in BASES:
                hp = path_hyperparameters(algo, robot, basis)
                assert hp["n_timesteps"] > 0 and hp["policy"] == "MlpPolicy"
                # one decision per path is a bandit: nothing after it to discount
                assert (hp["gamma"] == 0) == (basis in ("linear", "polynomial"))
    hp = path_hyperparameters("ppo", "planar3r", "linear",
                              {"learning_rate": 5e-4, "policy_kwargs": {"net_arch": [8]}})
    assert hp["learning_rate"] == 5e-4 and hp["policy_kwargs"]["net_arch"] == [8]
    assert "log_std_init" in hp["policy_kwargs"]  # overrides merge into policy_kwargs
    with pytest.raises(ValueError, match="unknown algo 'a2c'"):
        path_hyperparameters("a2c", "planar3r", "linear")
    # the leakage weight puts both robots' rewards on one scale: the PUMA leaks far less
    assert leakage_weight("puma560") > 100 * leakage_weight("planar3r")
