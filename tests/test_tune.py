"""ikgym tune: an Optuna study over path agents, shared through its storage; bad storages."""

import json
import sqlite3
import time

import pytest

from ikgym.benchmarks.pool import Terminated
from ikgym.benchmarks.rl import tune as tune_module
from ikgym.benchmarks.rl.generalize import discover, load_policy, read_agent, train_path_agent
from ikgym.benchmarks.rl.tune import open_study, storage_path, tune
from ikgym.fitting.files import Interrupted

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
        open_study("planar3r-ppo-paths", storage_path(url, tmp_path), "planar3r", "sac")
    with pytest.raises(ValueError, match="several workers need a storage"):
        tune("planar3r", "ppo", workers=2, out=tmp_path)


def test_a_locked_storage_is_a_clear_error(tmp_path):
    db = tmp_path / "locked.db"
    holder = sqlite3.connect(db)
    holder.execute("CREATE TABLE x (a)")
    holder.execute("BEGIN EXCLUSIVE")
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="is locked by another process"):
        open_study("s", storage_path(f"sqlite:///{db}", tmp_path), "planar3r", "ppo")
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


@pytest.mark.parametrize("storage, message", [
    ("postgresql://u:p@host/db", "only sqlite:///<file> or a journal file"),
    ("mysql+pymysql://x/y", "only sqlite:///<file>"),
    ("sqlite:////etc/tune.db", "leaves the output folder"),
    ("../../tune.log", "leaves the output folder"),
    ("/tmp/elsewhere.log", "leaves the output folder"),
    ("a\nb.log", "is not a file name"),
])
def test_storages_outside_the_output_folder_are_one_line(tmp_path, storage, message):
    with pytest.raises(ValueError, match=message) as info:
        tune("planar3r", "ppo", n_trials=1, storage=storage, out=tmp_path, **TINY)
    assert "\n" not in str(info.value)
    assert not [p for p in tmp_path.iterdir()]  # nothing written


def test_a_fifo_or_garbage_storage_is_one_line_and_never_hangs(tmp_path):
    import os

    os.mkfifo(tmp_path / "fifo.log")
    with pytest.raises(ValueError, match="not a regular file"):
        tune("planar3r", "ppo", n_trials=1, storage="fifo.log", out=tmp_path, **TINY)
    (tmp_path / "junk.db").write_bytes(b"not a database" * 100)
    with pytest.raises(ValueError, match="cannot be opened") as info:
        tune("planar3r", "ppo", n_trials=1, storage="junk.db", out=tmp_path, **TINY)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("study", ["../../x", "/abs/x", "a/b", "x\x1b[2J", "", ".hidden",
                                   "x" * 101])
def test_study_names_are_plain_file_names(tmp_path, study):
    with pytest.raises(ValueError, match="--study"):
        tune("planar3r", "ppo", n_trials=1, study=study, out=tmp_path, **TINY)
    assert not list(tmp_path.iterdir()) and not (tmp_path.parent.parent / "x.json").exists()


@pytest.mark.parametrize("signal", ["sigint", "sigterm"])
def test_an_interrupted_study_marks_its_trials_failed_and_says_what_it_kept(tmp_path, signal,
                                                                            monkeypatch):
    """Ctrl-C (or SIGTERM) in a trial: the storage keeps the study, the trial is FAIL (not
    RUNNING), and Ctrl-C's message names what was kept; a rerun continues the same study."""
    optuna = pytest.importorskip("optuna")
    real, calls = tune_module.objective, []

    def interrupted_second(trial, *args):
        calls.append(1)
        if len(calls) == 2:
            trial.study.ask()  # a trial a killed worker left RUNNING
            raise KeyboardInterrupt if signal == "sigint" else Terminated(15)
        return real(trial, *args)

    monkeypatch.setattr(tune_module, "objective", interrupted_second)
    raised = (pytest.raises(Interrupted, match=r"keeps 3 trials .*2 of this run interrupted, "
                            "marked") if signal == "sigint" else pytest.raises(Terminated))
    with raised:
        tune("planar3r", "ppo", n_trials=3, storage="tune.db", out=tmp_path, **TINY)
    study = open_study("planar3r-ppo-paths", storage_path("tune.db", tmp_path), "planar3r", "ppo")
    states = [t.state for t in study.get_trials(deepcopy=False)]
    assert optuna.trial.TrialState.RUNNING not in states
    assert states.count(optuna.trial.TrialState.FAIL) == 2
    monkeypatch.setattr(tune_module, "objective", real)
    assert tune("planar3r", "ppo", n_trials=1, storage="tune.db", out=tmp_path,
                **TINY)["trials"] == 4
