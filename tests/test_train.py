"""``ikgym train`` and agents on the leaderboard (benchmarks/rl/, bench wiring).

The smoke runs train tiny agents (one hidden layer of 8, a few hundred env steps of 1 s / 0.5 s
episodes), save them, reload them from their folders and score them with ``ikgym bench``'s
scenarios; CPU only, a few seconds in all. The rest checks the pieces: what an agent observes,
the one-step episode wrapper, the card and its hash, aggregation over seeds, bad input, and that
ikgym works without the ``rl`` extra.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from ikgym.benchmarks import leaderboard
from ikgym.benchmarks.bench import select_methods as methods
from ikgym.benchmarks.cli import main
from ikgym.benchmarks.rl import agents as agents_mod
from ikgym.benchmarks.rl.agents import AgentMethod, discover, observation_indices
from ikgym.benchmarks.rl.train import (
    ENV_ID,
    EpisodeDecision,
    evaluate,
    hyperparameters,
    train,
    train_env,
)
from ikgym.benchmarks.scenarios import make_env, rollout, run_scenario
from ikgym.envs import DynamicEnv, KinematicEnv, ZeroPolicy

TINY = {
    "ppo": {"n_steps": 64, "batch_size": 32, "n_epochs": 1, "policy_kwargs": {"net_arch": [8]}},
    "sac": {"learning_starts": 8, "batch_size": 8, "buffer_size": 200,
            "policy_kwargs": {"net_arch": [8]}},
}
SHORT = {"ppo": {"duration": 1.0}, "sac": {"duration": 0.5}}  # reach: 20 and 10 steps
CARD_KEYS = {"algo", "hyperparameters", "timesteps", "seed", "wall_time_s", "steps_per_second",
             "versions", "robot", "task", "mode", "model_sha256", "ritz_map", "eval_env_kwargs"}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A PPO step-mode and a SAC episode-mode agent, 256 and 200 env steps, in one folder."""
    pytest.importorskip("stable_baselines3")
    out = tmp_path_factory.mktemp("results") / "agents"
    cards = {}
    for algo, mode, steps in (("ppo", "step", 256), ("sac", "episode", 200)):
        card, folder = train("planar3r", algo, mode, "reach", steps, seed=1, out=out,
                             hyperparams=TINY[algo], env_kwargs=SHORT[algo], progress=False)
        cards[algo] = (card, folder)
    return out, cards


# -- hyperparameters as data ----------------------------------------------------------------------
@pytest.mark.parametrize("algo", ["ppo", "sac"])
@pytest.mark.parametrize("robot", list(ENV_ID))
@pytest.mark.parametrize("mode", ["episode", "step"])
def test_hyperparameters_are_read_from_the_yml_files(algo, robot, mode):
    import gymnasium as gym

    import ikgym.envs  # noqa: F401  (registers the ids)

    spec = gym.spec(ENV_ID[robot])  # the yml's key is the robot's registered kinematic env
    assert spec.kwargs["robot"] == robot and spec.entry_point.endswith("KinematicEnv")
    hp = hyperparameters(algo, robot, mode)
    assert {"n_timesteps", "policy", "policy_kwargs"} <= hp.keys()
    assert isinstance(hp["n_timesteps"], int) and hp["n_timesteps"] > 0
    assert isinstance(hp["learning_rate"], float)  # YAML 1.1 reads 1e-3 as a string: 1.0e-3
    assert hp["policy_kwargs"]["net_arch"] == [64, 64]
    hp["policy_kwargs"]["net_arch"].append(1)  # a fresh dict per call: the caller may edit it
    assert hyperparameters(algo, robot, mode)["policy_kwargs"]["net_arch"] == [64, 64]


def test_training_writes_model_and_complete_card(trained):
    out, cards = trained
    for algo, (card, folder) in cards.items():
        assert folder.parent == out and folder.name == f"planar3r-{algo}-{card['mode']}-reach-s1_1"
        on_disk = json.loads((folder / "card.json").read_text())
        assert CARD_KEYS <= on_disk.keys() and on_disk == json.loads(json.dumps(card))
        assert on_disk["model_sha256"] == agents_mod.sha256(folder / "model.zip")
        assert on_disk["weights_sha256"] == agents_mod.sha256(folder / "policy.safetensors")
        assert on_disk["timesteps"] >= on_disk["hyperparameters"]["n_timesteps"]
        assert on_disk["steps_per_second"] > 0 and on_disk["versions"]["stable-baselines3"]
        assert on_disk["eval_env_kwargs"] == {"residual_mode": card["mode"],
                                              "residual_scale": 0.1}
        assert not list(folder.glob(".*.tmp"))  # atomic writes leave no temporaries
    assert cards["sac"][0]["agent_steps"] == 20  # episode mode: one decision per 10-step episode


def test_bench_discovers_agents_as_methods(trained):
    out, _ = trained
    found = {m.name: m for m in methods(agents_dir=out) if isinstance(m, AgentMethod)}
    assert set(found) == {"ppo-step-reach-s1", "sac-episode-reach-s1"}
    ppo = found["ppo-step-reach-s1"]
    assert ppo.mode == "step" and ppo.robot == "planar3r" and ppo.group == "ppo-step-reach"
    assert ppo.env_kwargs == {"residual_mode": "step", "residual_scale": 0.1}
    c_star = ppo.ritz_map(None, 1e-3).coefficients.ravel()
    np.testing.assert_allclose(c_star, [0.485, -0.064, 0.107], atol=1e-3)  # eq. (22)


def test_agent_is_scored_by_the_bench_scenarios(trained):
    out, _ = trained
    for agent in discover(out):
        ritz = agent.ritz_map(None, 1e-3)
        ik, trace = run_scenario("ik", "planar3r", agent, ritz, True, 1, 0)
        assert np.isfinite(ik["leakage_mean"]) and trace.t.size == 301  # the standard 15 s run
        cyc, _ = run_scenario("cycle", "planar3r", agent, ritz, True, 1, 0)
        assert cyc["cycles_completed"] == 1 and np.isfinite(cyc["cycle_leakage_mean"])
        if agent.mode == "episode":  # held residual: still an extended Jacobian, repeatable
            assert cyc["repeatability_drift_K"] < 1e-5


def test_policy_is_the_trained_one_through_the_same_env(trained):
    """The bench's env, built from the Method, gives the training env's deterministic return."""
    _, cards = trained
    for algo, (card, _) in cards.items():
        agent = next(a for a in discover(trained[0]) if a.algo == algo)
        env = KinematicEnv("planar3r", "ej", "reach", ritz_map=agent.ritz_map(None, 0),
                           **SHORT[algo], **agent.env_kwargs)
        trace = rollout(env, agent.make_policy(env))
        assert trace.reward == pytest.approx(card["final_return"], rel=1e-9, abs=1e-12)


def test_agent_runs_in_the_dynamic_hold_scenario(trained):
    out, _ = trained
    agent = next(a for a in discover(out) if a.mode == "step")
    env = make_env("hold", "planar3r", agent.inverse, agent.ritz_map(None, 0), True, 1,
                   **agent.env_kwargs)
    assert isinstance(env, DynamicEnv)
    policy = agent.make_policy(env)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    # the dynamic observation is (sin q, cos q, q', e, y_d', t/T); the agent, trained on the
    # kinematic one, sees (sin q, cos q, e, y_d'): n = 3, m = 2 -> entries 0:6 and 9:13
    seen = np.concatenate([obs[0:6], obs[9:13]])
    expected, _ = policy.policy.predict(seen, deterministic=True)
    np.testing.assert_array_equal(action, expected)
    obs, reward, *_ = env.step(action)
    assert np.all(np.isfinite(obs)) and np.isfinite(reward)


def test_ikgym_bench_scores_agents_with_aggregates(trained, tmp_path):
    out, _ = trained
    code = main(["bench", "--quick", "--robot", "planar3r", "--methods",
                 "ppo-step-reach-s1,sac-episode-reach-s1", "--cycles", "1",
                 "--workers", "1", "--out", str(tmp_path), "--agents", str(out)])
    assert code == 0
    data = json.loads((tmp_path / "leaderboard.json").read_text())
    rows = {r["method"]: r for r in data["rows"]}
    assert rows["ppo-step-reach-s1"]["mode"] == "step"
    assert rows["sac-episode-reach-s1"]["mode"] == "episode"
    for name in ("ppo-step-reach-s1", "sac-episode-reach-s1"):
        assert all(rows[name].get(k) is not None for k in
                   ("leakage_mean", "repeatability_drift_K", "hold_ee_displacement",
                    "hold_ee_displacement_pymunk"))
    assert {a["method"] for a in data["aggregates"]} == {"ppo-step-reach (1 seed)",
                                                         "sac-episode-reach (1 seed)"}
    summary = data["meta"]["agents"]["planar3r/ppo-step-reach-s1"]
    assert summary["path"].endswith("planar3r-ppo-step-reach-s1_1")
    assert summary["timesteps"] == 256 and summary["mode"] == "step"
    assert "agents over seeds" in (tmp_path / "leaderboard.md").read_text()


# -- pieces -------------------------------------------------------------------------------------
def test_agent_observation_drops_phase_and_joint_rates():
    kin = KinematicEnv("planar3r", "ej", "reach")
    dyn = DynamicEnv("planar3r", "ej", "hold", duration=0.1)
    ok, _ = kin.reset(seed=0)
    od, _ = dyn.reset(seed=0)
    ik, idy = observation_indices(kin), observation_indices(dyn)
    assert ik.size == idy.size == 2 * 3 + 2 * 2
    np.testing.assert_array_equal(ok[ik][:6], od[idy][:6])  # sin q, cos q at the same q(0)
    np.testing.assert_array_equal(od[idy][6:], od[9:13])  # e and y_d', after q'
    assert ok.size == ik.size + 1  # only the phase is dropped in the kinematic env


def test_episode_decision_is_one_step_with_the_episode_return():
    inner = KinematicEnv("planar3r", "ej", "reach", residual_mode="episode", duration=1.0)
    obs, _ = inner.reset(seed=0)
    a = np.array([0.3, -0.5, 1.0], np.float32)
    total, done = 0.0, False
    while not done:
        _, r, term, trunc, _ = inner.step(a)
        total, done = total + r, term or trunc
    env = train_env("planar3r", "episode", "reach", None, {"duration": 1.0})
    assert isinstance(env, EpisodeDecision)
    env.reset(seed=0)
    _, reward, terminated, truncated, info = env.step(a)
    assert terminated and not truncated and info["env_steps"] == 20
    assert reward == pytest.approx(total, rel=1e-12)
    assert evaluate(env, ZeroPolicy(env.action_space)) < 0


def test_a_mismatched_or_partial_agent_folder_is_skipped(trained, tmp_path):
    src = trained[1]["ppo"][1]
    bad = tmp_path / "planar3r-ppo-step-reach-s9"
    bad.mkdir()
    (bad / "policy.safetensors").write_bytes((src / "policy.safetensors").read_bytes() + b"x")
    (bad / "card.json").write_text((src / "card.json").read_text())
    partial = tmp_path / "planar3r-ppo-step-reach-s8"
    partial.mkdir()
    (partial / "model.zip").write_bytes(b"half")
    (tmp_path / "unrelated").mkdir()
    with pytest.warns(UserWarning) as record:
        assert discover(tmp_path) == []
    text = " ".join(str(w.message) for w in record)
    assert "does not match its card" in text and "unreadable card.json" in text
    assert discover(tmp_path / "missing") == []


def test_aggregate_rows_report_mean_and_spread():
    rows = [{"robot": "planar3r", "method": f"ppo-episode-cycle-s{s}", "mode": "episode",
             "group": "ppo-episode-cycle", "seed": s, "leakage_mean": v, "pareto": s == 0,
             "repeatability_drift_K": 1e-8} for s, v in enumerate((1.0, 2.0, 3.0))]
    rows.append({"robot": "planar3r", "method": "ej-ritz", "mode": "-", "leakage_mean": 3.8,
                 "pareto": True})
    (agg,) = leaderboard.aggregate(rows)
    assert agg["method"] == "ppo-episode-cycle (3 seeds)" and agg["seeds"] == 3
    assert agg["leakage_mean"] == pytest.approx(2.0) and agg["leakage_mean_std"] == 1.0
    assert agg["pareto"] == "1/3" and agg["failures"] == 0
    md = leaderboard.markdown(leaderboard.rank(rows), {"version": "x", "seed": 0, "cycles": 1,
                                                        "quick": True, "seconds": 0.0})
    assert "| ppo-episode-cycle (3 seeds) | episode | 3 | 2 ± 1 |" in md
    assert "| ej-ritz | - | - | 3.8 |" in md


@pytest.mark.parametrize("args, message", [
    (["--algo", "dqn"], "invalid choice: 'dqn'"),
    (["--mode", "sometimes"], "unknown mode"),
    (["--task", "hold"], "unknown task"),
    (["--robot", "iiwa14"], "invalid choice: 'iiwa14'"),
    (["--timesteps", "0"], "timesteps must be an integer >= 1"),
    (["--timesteps", "1"], "timesteps 1 is below the minimum of 3840"),
    (["--seed", "-1"], "-1 is not in [0, 4294967295]"),
])
@pytest.mark.rl
def test_train_bad_input_exits_2_before_training(tmp_path, capsys, args, message):
    pytest.importorskip("stable_baselines3")  # without it, train says so first
    try:
        code = main(["train", "--out", str(tmp_path), "--no-progress", *args])
    except SystemExit as exit_:  # argparse's own errors (choices, bounded integers)
        code = exit_.code
    assert code == 2 and message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


# -- without the rl extra -----------------------------------------------------------------------
def test_train_without_the_rl_extra_says_how_to_install(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import now raises ImportError
    assert main(["train", "--out", str(tmp_path), "--timesteps", "10"]) == 2
    err = capsys.readouterr().err
    assert "pip install -e '.[rl]'" in err and "rl extra" in err
    assert list(tmp_path.iterdir()) == []


def test_bench_without_the_rl_extra_skips_agents_and_says_so(trained, monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.warns(UserWarning, match="rl.*extra"):
        found = methods(agents_dir=trained[0])
    assert [m.name for m in found] == [m.name for m in methods()]


BLOCK_TORCH = """
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('torch', 'stable_baselines3'):
            raise ImportError(f'No module named {name!r} (blocked)')
sys.meta_path.insert(0, Block())
from ikgym.benchmarks import bench, cli, methods, scenarios  # noqa
from ikgym.benchmarks.rl import agents, train  # noqa
import ikgym.envs  # noqa
assert cli.main(['fit', '--points', '64', '--json']) == 0
assert cli.main(['train', '--timesteps', '10']) == 2
assert len(bench.select_methods()) >= 6
assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules
print('OK')
"""


def test_ikgym_works_without_torch():
    proc = subprocess.run([sys.executable, "-c", BLOCK_TORCH], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().endswith("OK")
    assert "rl extra" in proc.stderr
