"""The closed-path distribution, the path-conditioned env, the oracle and the held-out scores."""

import json

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

from ikgym.benchmarks.rl.heldout import interval, oracle_fraction, summarise
from ikgym.benchmarks.rl.oracle import (
    ConstantPolicy,
    cycle_leakage,
    fit_over_paths,
    oracle_residual,
    quasi_static_leakage,
)
from ikgym.benchmarks.rl.path_env import PathCycleEnv, make_path_env
from ikgym.benchmarks.rl.paths import (
    FEATURE_POINTS,
    PathSampler,
    follow,
    load_paths,
    save_paths,
)
from ikgym.benchmarks.scenarios import rollout
from ikgym.fitting import approximation_error, integrands, make_basis, ritz_matrices


@pytest.fixture(scope="module")
def sampler3r():
    return PathSampler("planar3r")


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), robot=st.sampled_from(["planar3r", "puma560"]))
def test_sampled_paths_are_closed_reachable_and_inside_the_region(seed, robot):
    sampler = PathSampler(robot)
    paths = sampler.sample(np.random.default_rng(seed), 3)
    lo, hi = np.array(sampler.region.lo), np.array(sampler.region.hi)
    for p in paths:
        np.testing.assert_allclose(p.point(0.0), p.point(1.0), atol=1e-12)  # closed
        np.testing.assert_allclose(sampler.robot.forward(np.array(p.q0)), p.point(0.0),
                                   atol=1e-9)  # starts at k(q0): reachable
        assert np.all((lo <= p.q0) & (np.array(p.q0) <= hi))
    res = follow(sampler.robot, sampler.ritz_map, paths, sampler.region)
    assert res.ok.all()
    assert np.all((res.q >= lo) & (res.q <= hi))  # the whole joint path stays in the region
    np.testing.assert_allclose(sampler.robot.forward(res.q[:, 16]),
                               [p.point(16 / 48) for p in paths], atol=1e-8)


def test_the_batched_continuation_is_what_the_env_integrates(sampler3r):
    """follow()'s Newton continuation against the env's RK4 along a triangle: at corner B (end
    of the first rest-to-rest leg) and at the end of the cycle the joints agree."""
    rng = np.random.default_rng(5)
    path = next(p for p in sampler3r.sample(rng, 8) if p.family == "triangle")
    res = follow(sampler3r.robot, sampler3r.ritz_map, [path], sampler3r.region)
    env = PathCycleEnv("planar3r", path=path, cycles=1)
    trace = rollout(env, ConstantPolicy(np.zeros(3)))
    legs = int(round(2.0 / env.dt))
    np.testing.assert_allclose(trace.q[legs], res.q[0, 16], atol=1e-5)
    np.testing.assert_allclose(trace.q[-1], res.q[0, -1], atol=1e-5)


def test_env_takes_the_path_from_options_and_observes_it(sampler3r):
    env = make_path_env("planar3r", cycles=1)
    check_env(env.unwrapped, skip_render_check=True)
    path = sampler3r.sample(np.random.default_rng(1), 1)[0]
    obs, info = env.reset(seed=0, options={"path": path.to_dict()})
    assert info["path"] == path.to_dict()
    np.testing.assert_allclose(obs[-FEATURE_POINTS * 2:], path.features())
    assert env.observation_space.contains(obs)
    obs2, _ = env.reset(seed=0)
    obs3, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs2, obs3)  # the same seed, the same path
    # a user path without q0: its start is solved for inside the region
    given_ = {"family": "triangle", "points": [list(x) for x in path.array]}
    obs4, info = env.reset(options={"path": given_})
    np.testing.assert_allclose(obs4[-12:], path.features(), atol=1e-9)
    q0 = np.array(info["path"]["q0"])
    np.testing.assert_allclose(env.unwrapped.robot.forward(q0), path.point(0.0), atol=1e-7)


@pytest.mark.parametrize("points, match", [
    ([[0.5, 2.0], [0.5, 2.0], [0.2, 2.1]], "degenerate"),
    ([[0.5, 2.0], [0.6, 2.1], [0.7, 2.2]], "degenerate"),
    ([[5.0, 5.0], [0.5, 2.0], [0.3, 2.3]], "unreachable"),
    ([[0.5, 2.0], [0.2, 2.1]], "3 finite points"),
])
def test_bad_paths_are_refused(points, match):
    env = PathCycleEnv("planar3r", cycles=1)
    with pytest.raises(ValueError, match=match):
        env.reset(options={"path": {"family": "triangle", "points": points}})
    with pytest.raises(ValueError, match="family"):
        env.reset(options={"path": {"family": "spiral", "points": points}})


def test_a_test_set_of_another_robot_is_refused(tmp_path, sampler3r):
    paths = sampler3r.sample(np.random.default_rng(2), 2)
    f = save_paths(tmp_path / "t.json", "planar3r", paths)
    assert load_paths(f, "planar3r") == paths
    with pytest.raises(ValueError, match="for robot 'planar3r', not 'puma560'"):
        load_paths(f, "puma560")
    (tmp_path / "bad.json").write_text(json.dumps({"schema": "x"}))
    with pytest.raises(ValueError, match="not a test set"):
        load_paths(tmp_path / "bad.json", "planar3r")


def test_the_oracle_beats_or_equals_the_ritz_map_on_a_path(sampler3r):
    path = sampler3r.sample(np.random.default_rng(3), 1)[0]
    a, best, zero = oracle_residual("planar3r", sampler3r.ritz_map, path, 0.3, starts=1)
    assert best <= zero and np.all(np.abs(a) <= 1)
    env = make_path_env("planar3r", path=path, cycles=2, residual_mode="episode",
                        residual_scale=0.3)
    scored = rollout(env, ConstantPolicy(a))
    ritz = rollout(env, ConstantPolicy(np.zeros(3)))
    assert scored.leakage[1:].mean() <= ritz.leakage[1:].mean() * (1 + 1e-9)
    assert np.linalg.norm(scored.q[-1] - scored.q[0]) < 1e-4  # still repeatable


def test_the_fit_over_paths_minimises_the_functional_on_its_nodes(sampler3r):
    r, box = sampler3r.robot, sampler3r.ritz_map
    paths = sampler3r.sample(np.random.default_rng(4), 16)
    fitted, info = fit_over_paths(r, paths, box, sampler3r.region, iterations=1)
    nodes = follow(r, box, paths, sampler3r.region).q[:, :-1].reshape(-1, 3)
    Q, R, D = ritz_matrices(make_basis("linear", 3), integrands(r, nodes), nodes,
                            np.full(len(nodes), 1 / len(nodes)))
    e_fit = approximation_error(fitted.coefficients, Q, R, D)
    assert e_fit < approximation_error(box.coefficients, Q, R, D)
    assert info["paths"] == 16 and info["nodes"] == 16 * 48


def test_oracle_fraction_and_interval_arithmetic():
    assert oracle_fraction(3.0, ritz=5.0, oracle=1.0) == 0.5
    assert oracle_fraction(1.0, 5.0, 1.0) == 1.0 and oracle_fraction(7.0, 5.0, 1.0) == -0.5
    assert oracle_fraction(1.0, 5.0, 5.0) is None
    mean, half = interval([1.0, 2.0, 3.0])
    assert mean == 2.0 and half == pytest.approx(4.302653 / np.sqrt(3), rel=1e-6)
    assert interval([2.0]) == (2.0, None)


def test_summary_rows_aggregate_agents_over_seeds():
    from ikgym.benchmarks.rl.generalize import PathAgent
    from ikgym.benchmarks.rl.heldout import HeldoutMethod

    def unit(L, d=0.0, singular=None):
        return {"leakage": L, "drift_K": d, "singular": singular}

    card = json.dumps({"decisions": 10, "wall_time_s": 1.0})
    agents = [HeldoutMethod(f"ppo-linear-s{s}", kind="agent",
                            agent=PathAgent(f"ppo-linear-s{s}", "ppo-linear", "", card))
              for s in (0, 1)]
    methods = [HeldoutMethod("ej-ritz"), HeldoutMethod("oracle", kind="oracle"), *agents]
    per_path = {"ej-ritz": [unit(4.0), unit(6.0)], "oracle": [unit(1.0), unit(1.0)],
                "ppo-linear-s0": [unit(3.0), unit(3.0)],
                "ppo-linear-s1": [unit(1.0), unit(3.0, singular="x")]}
    rows = {r["method"]: r for r in summarise(per_path, methods)}
    assert rows["ppo-linear-s0"]["oracle_fraction"] == 0.5
    assert rows["ppo-linear-s1"]["oracle_fraction"] == 0.75
    group = rows["ppo-linear"]
    assert group["seeds"] == 2 and group["oracle_fraction"] == 0.625
    assert group["failures"] == 1
    assert group["oracle_fraction_ci95"] == pytest.approx(12.7062 * 0.125, rel=1e-4)


def test_the_oracles_surrogate_is_the_envs_leakage(sampler3r):
    """The Newton continuation's mean leakage equals the RK4 env's along the same cycle."""
    path = sampler3r.sample(np.random.default_rng(6), 1)[0]
    env = PathCycleEnv("planar3r", path=path, cycles=1, residual_mode="episode",
                       residual_scale=0.3)
    actions = np.array([[0.0, 0.0, 0.0], [0.5, -0.5, -0.3]])
    fast = quasi_static_leakage(env.robot, env.inverse.map, path, actions, 0.3)
    np.testing.assert_allclose(fast, [cycle_leakage(env, a) for a in actions], rtol=1e-5)


def test_the_blend_is_a_right_inverse_whose_leakage_is_alpha_squared(sampler3r):
    from ikgym.benchmarks.rl.blend import blend_kwargs

    path = sampler3r.sample(np.random.default_rng(8), 1)[0]
    env = make_path_env("planar3r", path=path, cycles=1, **blend_kwargs())
    blend = env.unwrapped.core.inverse
    ej = make_path_env("planar3r", "ej", path=path, cycles=1).unwrapped.core.inverse
    assert blend.name == "blend" and env.action_space.shape == (1,)
    robot = env.unwrapped.robot
    q = np.random.default_rng(0).uniform(0.2, 1.3, (5, 3))
    J, M = robot.jacobian(q), robot.inertia(q)
    for a in (-1.0, -0.3, 0.4, 1.0):
        alpha = (a + 1) / 2
        action = np.full((5, 1), a)
        Jinv = blend.matrix(q, J, M, action, {})
        np.testing.assert_allclose(J @ Jinv, np.broadcast_to(np.eye(2), (5, 2, 2)), atol=1e-10)
        np.testing.assert_allclose(blend.leakage(q, J, M, action, {}),
                                   alpha**2 * ej.leakage(q, J, M, np.zeros((5, 3)), {}),
                                   rtol=1e-9, atol=1e-20)
    for a, inverse in ((1.0, "ej"), (-1.0, "dc")):
        blended = rollout(env, ConstantPolicy([a]))
        plain = rollout(make_path_env("planar3r", inverse, path=path, cycles=1),
                        ConstantPolicy(np.zeros(3)))
        np.testing.assert_allclose(blended.q, plain.q, atol=1e-10)


def test_ikgym_heldout_scores_and_refuses_another_robots_test_set(tmp_path, capsys):
    from ikgym.benchmarks.cli import main

    args = ["heldout", "--robot", "planar3r", "--paths", "2", "--cycles", "1", "--methods",
            "dc", "--agents", str(tmp_path / "none"), "--out", str(tmp_path)]
    assert main(args) == 0
    data = json.loads((tmp_path / "heldout.json").read_text())["planar3r"]
    rows = {r["method"]: r for r in data["rows"]}
    assert set(rows) == {"ej-ritz", "oracle", "dc"}
    assert rows["oracle"]["oracle_fraction"] == 1.0 and rows["ej-ritz"]["oracle_fraction"] == 0
    assert rows["oracle"]["heldout_leakage"] <= rows["ej-ritz"]["heldout_leakage"]
    assert rows["dc"]["heldout_leakage"] < 1e-20 and rows["dc"]["unclosed"] == 2
    assert len(load_paths(tmp_path / "heldout_paths_planar3r.json", "planar3r")) == 2
    assert main(args) == 0  # a rerun reuses every unit and gives the same table
    again = json.loads((tmp_path / "heldout.json").read_text())["planar3r"]
    assert again["meta"]["units_computed"] == 0 and again["meta"]["units_reused"] == 6
    assert again["rows"] == data["rows"]
    before = (tmp_path / "heldout.json").read_bytes()
    code = main([*args[:2], "puma560", *args[3:], "--test-set",
                 str(tmp_path / "heldout_paths_planar3r.json")])
    assert code == 2 and "not 'puma560'" in capsys.readouterr().err
    assert (tmp_path / "heldout.json").read_bytes() == before  # nothing written over it


def test_the_guard_falls_back_to_the_ritz_map_where_the_chosen_map_cannot_follow(sampler3r):
    from ikgym.benchmarks.rl.heldout import guarded

    path = sampler3r.sample(np.random.default_rng(5), 1)[0]
    ritz = sampler3r.ritz_map
    env = make_path_env("planar3r", path=path, ritz_map=ritz, cycles=1, residual_scale=0.3)
    zero = ConstantPolicy(np.zeros(3))
    assert guarded(env, zero, ritz, path) == (zero, False)  # the Ritz map follows every path
    # a residual that puts c = c* + 0.3 a in the row space of J(q0): [J; Dh] singular at q0
    J = sampler3r.robot.jacobian(np.array(path.q0))
    null = np.linalg.svd(J)[2][-1]
    a = -(null @ ritz.coefficients.ravel()) * null / 0.3
    assert np.abs(a).max() <= 1
    policy, fell_back = guarded(env, ConstantPolicy(a), ritz, path)
    assert fell_back and np.all(policy.predict(None)[0] == 0)


def test_bench_heldout_adds_the_columns_and_the_path_only_methods(tmp_path):
    from ikgym.benchmarks.bench import bench
    from ikgym.benchmarks.leaderboard import HELDOUT_COLUMNS

    rows, meta = bench("planar3r", ["pinv", "ej-ritz"], quick=True, out=tmp_path, workers=1,
                       cycles=1, progress=False, heldout=2, paths_dir=tmp_path / "none")
    by = {r["method"]: r for r in rows}
    held = json.loads((tmp_path / "heldout.json").read_text())["planar3r"]
    scored = {r["method"]: r for r in held["rows"]}
    for name in ("pinv", "ej-ritz"):  # leaderboard rows carry the held-out scores
        assert by[name]["mode"] == "-" and by[name]["leakage_mean"] > 0
        for c in HELDOUT_COLUMNS:
            assert by[name][c] == scored[name][c]
    assert by["ej-ritz"]["oracle_fraction"] == 0
    # methods that exist only on closed paths are rows of their own, outside the ranking
    assert by["oracle"]["mode"] == "paths" and by["oracle"]["oracle_fraction"] == 1
    assert by["oracle"]["pareto"] is None and "leakage_mean" not in by["oracle"]
    assert {"dc", "ej-ritz-paths", "blend-0.5"} <= set(by)
    assert meta["heldout"]["planar3r"]["paths"] == 2
    text = (tmp_path / "leaderboard.md").read_text()
    assert "held-out closed paths (2 paths)" in text and "| oracle | paths |" in text
    assert "heldout_leakage" in (tmp_path / "leaderboard.csv").read_text().splitlines()[0]
    with pytest.raises(ValueError, match="--heldout scores closed paths"):
        bench("panda", quick=True, out=tmp_path / "p", heldout=2)
    with pytest.raises(ValueError, match="heldout"):
        bench("planar3r", quick=True, out=tmp_path / "p", heldout=10**6)


def test_the_repeatability_term_charges_leaving_the_ritz_level_set(sampler3r):
    from ikgym.benchmarks.rl.blend import RepeatabilityTerm

    path = sampler3r.sample(np.random.default_rng(9), 1)[0]
    plain = make_path_env("planar3r", path=path, cycles=1, residual_mode="step")
    env = RepeatabilityTerm(make_path_env("planar3r", path=path, cycles=1, residual_mode="step"))
    for a, moves in ((np.zeros(3), False), (np.full(3, 0.5), True)):
        obs, _ = env.reset()
        plain.reset()
        for _ in range(10):
            _, r, *_, info = env.step(a)
            _, r0, *_ = plain.step(a)
        h = env.map.h(info["q"])
        assert info["level_set_gap"] == pytest.approx(float(np.sum((h - env.h0) ** 2)))
        assert (info["level_set_gap"] > 1e-8) == moves
        assert r == pytest.approx(r0 - 10.0 * info["level_set_gap"] * 0.05)
    with pytest.raises(ValueError, match="residual_mode='step'"):
        RepeatabilityTerm(make_path_env("planar3r", path=path, cycles=1, residual_mode="episode"))
