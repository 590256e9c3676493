"""The closed-path distribution, the path-conditioned env, the planner and the held-out scores."""

import functools
import json

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

from ikgym.benchmarks.paths.chart import ChartAction, chart
from ikgym.benchmarks.paths.closed import (
    FEATURE_POINTS,
    ClosedPath,
    PathSampler,
    follow,
    load_paths,
    save_paths,
)
from ikgym.benchmarks.paths.path_env import PathCycleEnv, make_path_env
from ikgym.benchmarks.paths.planner import (
    ConstantPolicy,
    cycle_leakage,
    fit_over_paths,
    plan,
    quasi_static_leakage,
    surrogate,
)
from ikgym.benchmarks.protocol import statistics
from ikgym.benchmarks.protocol.statistics import path_replicates
from ikgym.benchmarks.rl.heldout import HeldoutMethod, summarise
from ikgym.benchmarks.scenarios import rollout
from ikgym.fitting import approximation_error, integrands, make_basis, ritz_matrices


@pytest.fixture(scope="module")
def sampler3r():
    """The paths the linear Ritz map follows (criteria "map"), for the map-based checks."""
    return PathSampler("planar3r", criteria="map")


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
    res = follow(sampler.robot, None, paths, None)  # the model-level witness path
    assert res.ok.all()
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


def test_the_planner_beats_or_equals_the_ritz_map_and_its_choice_closes(sampler3r):
    path = sampler3r.sample(np.random.default_rng(3), 1)[0]
    ch = chart("planar3r", sampler3r.ritz_map)
    found = plan("planar3r", ch, path, starts=1, probes=8)
    assert found.leakage <= found.zero and np.all(np.abs(found.z) <= 1)
    env = make_path_env("planar3r", path=path, ritz_map=ch.map(found.z), cycles=2)
    scored = rollout(env, ConstantPolicy(np.zeros(3)))
    assert scored.leakage[1:].mean() == pytest.approx(found.leakage, rel=0.05)
    assert np.linalg.norm(scored.q[-1] - scored.q[0]) < 1e-4  # still repeatable


def test_the_planner_is_within_a_percent_of_a_dense_search_in_its_box(sampler3r):
    """On the 3R the chart has k = 2 dimensions: a 41 x 41 grid of the surrogate is the
    independent check of the planner's optimum."""
    ch = chart("planar3r", sampler3r.ritz_map)
    for path in sampler3r.sample(np.random.default_rng(11), 2):
        found = plan("planar3r", ch, path, measure=False)
        g = np.linspace(-1, 1, 41)
        grid = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
        dense = surrogate(sampler3r.robot, ch, path, 0.05)(grid)
        assert found.surrogate <= np.min(dense) * 1.01


def test_the_chart_removes_exactly_the_directions_that_leave_the_inverse_unchanged():
    from ikgym.benchmarks.rl.generalize import base_map
    from ikgym.fitting import AugmentingMap

    rng = np.random.default_rng(0)
    for robot in ("planar3r", "puma560"):
        ritz = base_map(robot, "linear")
        ch = chart(robot, ritz)
        p, s = ritz.coefficients.shape
        assert ch.k == p * s - s * s
        np.testing.assert_allclose(ch.B.T @ ch.B, np.eye(ch.k), atol=1e-12)
        np.testing.assert_allclose(ch.B.T @ ritz.coefficients.ravel(), 0, atol=1e-12)
        r = PathSampler(robot).robot
        q = rng.uniform(0.3, 1.2, (4, r.n))
        J = r.jacobian(q)
        scaled = AugmentingMap(ritz.basis, 3.7 * ritz.coefficients)
        np.testing.assert_allclose(ritz.inverse(J, q), scaled.inverse(J, q), atol=1e-10)
        z = rng.uniform(-1, 1, ch.k)
        env = make_path_env(robot, ritz_map=ritz, residual_mode="episode",
                            residual_scale=ch.env_scale(), cycles=1)
        wrapped = ChartAction(env, ch)
        a = wrapped.action(z)
        assert np.all(np.abs(a) <= 1 + 1e-6)
        np.testing.assert_allclose(env.unwrapped.inverse.coefficients(a), ch.coefficients(z),
                                   atol=1e-6)


def test_the_figure_eight_is_closed_and_its_rate_is_the_derivative():
    path = ClosedPath("eight", (0.7, 0.8, 0.6), ((1.0, 1.5), (0.2, 0.1), (-0.1, 0.3)))
    np.testing.assert_allclose(path.point(0.0), path.point(1.0), atol=1e-12)
    ref = path.reference(2, 6.0)
    for t in (0.7, 2.9, 7.3):
        h = 1e-6
        rate = (ref(t + h)[0] - ref(t - h)[0]) / (2 * h)
        np.testing.assert_allclose(ref(t)[1], rate, atol=1e-6)


def test_model_level_test_sets_favour_no_map(sampler3r):
    """The model-filtered set keeps paths the linear Ritz map cannot follow."""
    model = PathSampler("planar3r").sample(np.random.default_rng(0), 24)
    assert PathSampler("planar3r").check(model).ok.all()
    by_map = follow(sampler3r.robot, sampler3r.ritz_map, model, sampler3r.region)
    assert not by_map.ok.all()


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


def test_the_hierarchical_bootstrap_covers_the_mean_and_pairs_the_paths():
    rng = np.random.default_rng(0)
    index = path_replicates(40)
    base = rng.lognormal(0, 1, 40)
    seeds = base + rng.normal(0, 0.1, (5, 40))
    mean, lo, hi = statistics.interval(seeds, index)
    assert lo < mean < hi and mean == pytest.approx(seeds.mean())
    better = seeds - 0.05  # uniformly better on every path: paired, the difference is sure
    test = statistics.paired(better, seeds, index)
    assert test["hi"] < 0 and test["p_bootstrap"] < 0.01 and test["better_paths"] == 40
    same = statistics.paired(seeds, seeds, index)
    assert same["difference"] == 0 and same["p_bootstrap"] > 0.5  # seeds resampled apart


def _unit(L, d=0.0, closure=1e-9, margin=0.5, singular=False):
    return {"leakage": L, "drift_K": d, "closure_1": closure, "margin": margin,
            "singular": singular, "leaves_box": False, "z": None}


def test_summary_rows_lead_with_failures_and_medians_and_guard_every_method_alike():
    methods = [HeldoutMethod("ej-ritz"), HeldoutMethod("planner", "planner"),
               HeldoutMethod("dc", inverse="dc"), HeldoutMethod("pinv", inverse="pinv")]
    per_path = {"ej-ritz": [_unit(4.0), _unit(6.0), _unit(1e3, d=0.1, closure=None, singular=True)],
                "planner": [_unit(1.0), _unit(2.0), _unit(3.0)],
                "dc": [_unit(0.0, 0.1, 0.05, None)] * 3,
                "pinv": [_unit(8.0, margin=None)] * 3}
    rows = {r["method"]: r for r in summarise(per_path, methods, path_replicates(3), 0.02)}
    ritz = rows["ej-ritz"]  # the failing run's 1e3 enters no headline figure
    assert ritz["failure_rate"] == pytest.approx(1 / 3) and ritz["leakage_median"] == 6.0
    assert ritz["leakage_closed"] == 5.0 and "heldout_leakage" not in ritz
    assert rows["dc"]["failure_rate"] == 1 and rows["dc"]["leakage_closed"] is None
    guarded_dc = rows["dc+guard"]  # dc does not close: ej-ritz, then pinv where it fails
    assert guarded_dc["fell_back"] == 1 and guarded_dc["failure_rate"] == 0
    assert guarded_dc["fallbacks"] == {"ej-ritz": pytest.approx(2 / 3),
                                       "pinv": pytest.approx(1 / 3)}
    assert guarded_dc["leakage_median"] == 6.0
    assert rows["planner+guard"]["fell_back"] == 0 and rows["planner"]["gain_median"] == 1.0
    vs = rows["planner"]["vs_ritz"]  # lower on every path, one where ej-ritz stopped
    assert vs["lower"] == 3 and vs["higher"] == 0 and vs["fails_only_theirs"] == 1
    assert vs["median_difference"] == -3.5 and vs["method"] == "ej-ritz"
    assert rows["ej-ritz"]["vs_planner"]["higher"] == 3


def test_the_guard_falls_back_to_the_first_method_that_passes_its_own_rehearsal():
    from ikgym.benchmarks.rl.heldout import guarded

    bad, near = _unit(1.0, closure=1e-2), _unit(2.0, margin=0.01)
    chain = [("ej-ritz", bad), ("ej-ritz-poly2", near), ("pinv", _unit(9.0, margin=None))]
    assert guarded(_unit(0.5), chain, 0.02)["fallback"] is None  # it passes: itself
    assert guarded(bad, chain, 0.02)["fallback"] == "pinv"
    assert guarded(bad, chain, 0.005)["fallback"] == "ej-ritz-poly2"  # the margin decides
    none = guarded(bad, chain[:2], 0.02)  # nothing passes: a failure, never a silent run
    assert none["failed"] and none["fell_back"] and none["fallback"] is None


def test_the_planners_surrogate_is_the_envs_leakage(sampler3r):
    """The Newton continuation's mean leakage equals the RK4 env's along the same cycle."""
    sampler3r.clear()  # the same path whatever the tests before drew
    path = sampler3r.sample(np.random.default_rng(6), 1)[0]
    env = PathCycleEnv("planar3r", path=path, cycles=1, residual_mode="episode",
                       residual_scale=0.3)
    actions = np.array([[0.0, 0.0, 0.0], [0.5, -0.5, -0.3]])
    c = env.inverse.coefficients(actions)
    fast = quasi_static_leakage(env.robot, env.inverse.map, path, c)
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


def test_ikgym_heldout_scores_reuses_and_refuses_another_robots_test_set(tmp_path, capsys,
                                                                         monkeypatch):
    from ikgym.benchmarks.cli import main
    from ikgym.benchmarks.rl import heldout as H

    monkeypatch.setattr(H, "LABEL_PATHS", 3)
    args = ["heldout", "--robot", "planar3r", "--paths", "2", "--cycles", "1", "--methods",
            "dc", "--agents", str(tmp_path / "none"), "--out", str(tmp_path), "--workers", "1"]
    assert main(args) == 0
    assert "it/s" not in capsys.readouterr().err  # stderr is no terminal: no progress bars
    data = json.loads((tmp_path / "heldout.json").read_text())["planar3r"]
    rows = {r["method"]: r for r in data["sets"]["model"]["rows"]}
    assert {"ej-ritz", "planner", "dc", "dc+guard", "planner+guard"} <= set(rows)
    assert rows["planner"]["gain_median"] == 1.0 and rows["ej-ritz"]["gain_median"] == 0
    assert rows["planner"]["leakage_median"] <= rows["ej-ritz"]["leakage_median"]
    assert rows["dc"]["leakage_median"] < 1e-20 and rows["dc"]["failure_rate"] == 1
    assert rows["dc+guard"]["fell_back"] == 1 and rows["dc+guard"]["failure_rate"] == 0
    assert len(load_paths(tmp_path / "heldout_paths_planar3r.json", "planar3r")) == 2
    assert len(load_paths(tmp_path / "heldout_paths_planar3r_shifted.json", "planar3r")) == 2
    assert main(args) == 0  # a rerun reuses every unit and gives the same table
    again = json.loads((tmp_path / "heldout.json").read_text())["planar3r"]
    assert again["meta"]["units_computed"] == 0
    assert again["sets"]["model"]["rows"] == data["sets"]["model"]["rows"]
    # a forged cache entry (negative leakage) is not published: it is recomputed
    text = (tmp_path / "heldout.json").read_text()
    forged = json.loads(text)
    forged["planar3r"]["sets"]["model"]["per_path"]["dc"][0]["leakage"] = -1e9
    (tmp_path / "heldout.json").write_text(json.dumps(forged))
    assert main(args) == 0
    third = json.loads((tmp_path / "heldout.json").read_text())["planar3r"]
    assert third["meta"]["units_computed"] == 1 and third["meta"]["cache_rejected"] == 1
    assert third["sets"]["model"]["rows"] == data["sets"]["model"]["rows"]
    before = (tmp_path / "heldout.json").read_bytes()
    code = main([*args[:2], "puma560", *args[3:], "--test-set",
                 str(tmp_path / "heldout_paths_planar3r.json")])
    assert code == 2 and "not 'puma560'" in capsys.readouterr().err
    assert (tmp_path / "heldout.json").read_bytes() == before  # nothing written over it


def test_the_guard_refuses_a_map_at_its_extended_singularity(sampler3r):
    from ikgym.benchmarks.rl.heldout import GUARD_MARGIN, extended_margin, guard_passes
    from ikgym.fitting import AugmentingMap

    path = sampler3r.sample(np.random.default_rng(5), 1)[0]
    ritz = sampler3r.ritz_map
    q0 = np.array(path.q0)
    assert extended_margin(sampler3r.robot, ritz, q0[None]) > max(GUARD_MARGIN.values())
    # c in the row space of J(q0): [J; Dh] is singular at q0, whatever the scale of c
    J = sampler3r.robot.jacobian(q0)
    c = ritz.coefficients.ravel()
    null = np.linalg.svd(J)[2][-1]
    for scale in (1e-3, 1.0, 1e3):
        singular = AugmentingMap(ritz.basis, scale * (c - (null @ c) * null))
        assert extended_margin(sampler3r.robot, singular, q0[None]) < 1e-9
    unit = {"closure_1": 1e-9, "margin": 1e-12}
    margin = GUARD_MARGIN["planar3r"]
    assert not guard_passes(unit, 0.02) and guard_passes({**unit, "margin": 0.5}, margin)
    assert not guard_passes({"closure_1": 1e-3, "margin": 0.5}, margin)


def test_bench_heldout_adds_the_columns_and_the_path_only_methods(tmp_path, monkeypatch):
    from ikgym.benchmarks.bench import bench
    from ikgym.benchmarks.leaderboard import HELDOUT_FIGURES
    from ikgym.benchmarks.rl import heldout as H

    monkeypatch.setattr(H, "LABEL_PATHS", 3)
    monkeypatch.setattr(H, "FIT_PATHS", 32)  # the plumbing, not the fits' or plans' quality
    monkeypatch.setattr(H, "plan", functools.partial(plan, starts=1, probes=4))
    rows, meta = bench("planar3r", ["pinv", "ej-ritz"], quick=True, out=tmp_path, workers=1,
                       cycles=1, progress=False, heldout=2, paths_dir=tmp_path / "none")
    by = {r["method"]: r for r in rows}
    held = json.loads((tmp_path / "heldout.json").read_text())["planar3r"]
    scored = {r["method"]: r for r in held["sets"]["model"]["rows"]}
    for name in ("pinv", "ej-ritz"):  # leaderboard rows carry the held-out scores
        assert by[name]["mode"] == "-" and by[name]["leakage_mean"] > 0
        for c, column in HELDOUT_FIGURES.items():
            assert by[name][f"heldout_{column}"] == scored[name].get(c)
    assert by["ej-ritz"]["heldout_gain_median"] == 0
    # methods that exist only on closed paths are rows of their own, outside the ranking
    assert by["planner"]["mode"] == "paths" and by["planner"]["heldout_gain_median"] == 1
    assert by["planner"]["pareto"] is None and "leakage_mean" not in by["planner"]
    assert {"dc", "ej-ritz-paths", "blend-0.5", "amortized-knn", "pinv+guard"} <= set(by)
    assert meta["heldout"]["planar3r"]["paths"] == 2
    text = (tmp_path / "leaderboard.md").read_text()
    assert "held-out closed paths (2 paths)" in text and "| planner | paths |" in text
    assert "heldout_failure_rate" in (tmp_path / "leaderboard.csv").read_text().splitlines()[0]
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
