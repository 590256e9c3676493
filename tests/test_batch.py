"""Held-out rows on the vector engine: each row equals its single path env (score_unit)."""

from pathlib import Path

import numpy as np
import pytest

from ikgym.benchmarks.methods import BASELINES
from ikgym.benchmarks.paths.batch import NEVER_MOVED, Row, make_vector_env, reset_options, run_rows
from ikgym.benchmarks.paths.chart import ResidualChart
from ikgym.benchmarks.paths.closed import ClosedPath, load_paths
from ikgym.benchmarks.rl import heldout as H
from ikgym.benchmarks.rl.blend import blend_kwargs
from ikgym.benchmarks.rl.generalize import FIT_TOL
from ikgym.fitting import AugmentingMap
from ikgym.inverses import CONDITION_FLOOR, conditioning
from ikgym.robots import make_robot

FIELDS = ("leakage", "drift_K", "cycles", "closure_1", "singular", "margin", "leaves_box")


RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def _paths(robot, count):
    """The first ``count`` published shifted test paths (triangles, ellipses, eights)."""
    return load_paths(RESULTS / f"heldout_paths_{robot}_shifted.json", robot)[:count]


@pytest.fixture(scope="module")
def shifted3r():
    return _paths("planar3r", 12)


def _ritz(robot) -> dict:
    """The linear Ritz map (the held-out ``ej-ritz``)."""
    return BASELINES["ej-ritz"].ritz_map(make_robot(robot), FIT_TOL).to_dict()


def _same(single: dict, row: dict):
    for key in FIELDS:
        a, b = single[key], row[key]
        if isinstance(a, float):
            assert b == pytest.approx(a, rel=1e-12, abs=1e-300), key
        else:
            assert a == b, key


def test_chart_rows_equal_their_single_envs_including_rows_that_stop_singular(shifted3r):
    ritz = _ritz("planar3r")
    chart = ResidualChart(AugmentingMap.from_dict(ritz), 4.0)
    draws = np.random.default_rng(1).uniform(-1, 1, (len(shifted3r), 8, chart.k))
    pick = [0, 5, 1, 2, 1, 7, 2, 2, 0, 1, 2, 0]  # five of these residuals stop singular
    zs = draws[np.arange(len(shifted3r)), pick]
    method = H.HeldoutMethod("z", kind="chart", ritz=ritz, kappa=4.0, z=tuple(map(tuple, zs)))
    single = [H.score_unit("planar3r", method, p.to_dict(), 3, i)
              for i, p in enumerate(shifted3r)]
    rows = run_rows("planar3r", [Row(p, chart.map(z)) for p, z in zip(shifted3r, zs,
                                                                       strict=True)],
                    3, base=chart.ritz, chunk=5)  # chunks and families mixed
    assert {p.family for p in shifted3r} == {"triangle", "ellipse", "eight"}
    assert any(s["singular"] for s in single) and not all(s["singular"] for s in single)
    for s, r in zip(single, rows, strict=True):
        _same(s, r)


def test_fixed_and_blend_rows_equal_their_single_envs():
    paths = _paths("puma560", 3)
    ritz = _ritz("puma560")
    fixed = H.HeldoutMethod("ej-ritz", ritz=ritz)
    single = [H.score_unit("puma560", fixed, p.to_dict(), 2) for p in paths]
    rows = run_rows("puma560", [Row(p) for p in paths], 2,
                    ritz_map=AugmentingMap.from_dict(ritz))
    for s, r in zip(single, rows, strict=True):
        _same(s, r)
    blend = H.HeldoutMethod("blend-0.25", kind="blend", ritz=ritz, alpha=0.25)
    single = [H.score_unit("puma560", blend, p.to_dict(), 2) for p in paths]
    rows = run_rows("puma560", [Row(p, action=[2 * 0.25 - 1]) for p in paths], 2,
                    ritz_map=AugmentingMap.from_dict(ritz), **blend_kwargs())
    for s, r in zip(single, rows, strict=True):
        _same(s, r)
        assert r["margin"] is None


def test_per_row_references_are_checked_and_survive_an_autoreset(shifted3r):
    triangle = next(p for p in shifted3r if p.family == "triangle")
    ellipse = next(p for p in shifted3r if p.family == "ellipse")
    env = make_vector_env("planar3r", 2, 1)
    with pytest.raises(ValueError, match="group the rows by kind"):
        env.reset(options=reset_options([triangle, ellipse], 1))
    with pytest.raises(ValueError, match="one reference per row"):
        env.reset(options=reset_options([ellipse], 1))
    others = [p for p in shifted3r if p.family == "ellipse"][:2]
    env.reset(options=reset_options(others, 1))
    points = env.core._ref_points.copy()
    env.reset(options={"reset_mask": np.array([True, False])})  # an autoreset of row 0
    np.testing.assert_array_equal(env.core._ref_points, points)
    np.testing.assert_allclose(env.core.q[0], others[0].q0)


def test_score_rows_is_score_unit_for_every_kind_of_method(shifted3r):
    ritz = _ritz("planar3r")
    paths = [p.to_dict() for p in shifted3r[:3]]
    z = ((0.2, -0.1), (-0.3, 0.4), (0.1, 0.1))
    methods = [H.HeldoutMethod("ej-ritz", ritz=ritz), H.HeldoutMethod("dls", inverse="dls"),
               H.HeldoutMethod("blend-0.5", "blend", "blend", alpha=0.5),
               H.HeldoutMethod("amortized-x", "chart", ritz=ritz, kappa=4.0, z=z)]
    for m in methods:
        rows = H.score_rows("planar3r", m, paths[1:], 3, [1, 2])  # indices pick the z
        for i, row in zip([1, 2], rows, strict=True):
            single = H.score_unit("planar3r", m, paths[i], 3, i)
            _same(single, row)
            assert row["z"] == single["z"] and row["seconds"] > 0


#: h(q) = c^T q on the planar 3R, c[1] tuned (bisection) so that step 11 of SINGULAR_PATH lands
#: on det [J; c^T] = 0: its Hadamard ratio (the env's conditioning, singular below 1e-12) is
#: rounding there (~1e-16) and above 1e-4 at every earlier state and RK4 stage; the crossing is
#: steep, so relative changes of c or of the path up to 1e-8 still land below the floor
SINGULAR_C = (0.4, -2.0863279261185457, -0.7)
#: the published shifted planar-3R test path 11
SINGULAR_PATH = ClosedPath("eight", (1.0112360699383955, 1.3745315559763582, 0.24038826458727577),
                           ((-1.0669698595790718, 2.0262928078974136),
                            (-0.19859892434381612, 0.520529584969383),
                            (0.6948429151347132, 0.24614677328548193)))


def test_a_step_whose_leakage_is_undefined_leaves_the_mean_finite():
    """A run that lands on the extended singularity (SINGULAR_C) has leakage inf there and
    stops singular at the next step: the single env's mean is inf, which the cache refuses.
    The row reports the mean over the steps where it is defined, and the single env's other
    fields."""
    ritz = {"schema": "ikgym.augmenting_map/1", "basis": {"name": "linear", "n": 3},
            "coefficients": [[c] for c in SINGULAR_C]}
    h = AugmentingMap.from_dict(ritz)
    (traced,) = run_rows("planar3r", [Row(SINGULAR_PATH)], 3, ritz_map=h, trace=True)
    q, step = traced["q"], traced["step_leakage"]
    ratio = conditioning(np.concatenate([make_robot("planar3r").jacobian(q), h.Dh(q)], -2))
    assert len(q) == 13 and ratio[-1] < 0.01 * CONDITION_FLOOR  # lands at step 11, stops
    assert ratio[:11].min() > 1e8 * CONDITION_FLOOR
    assert np.isinf(step[-2:]).all() and np.isfinite(step[:-2]).all()
    method = H.HeldoutMethod("h", ritz=ritz)
    single = H.score_unit("planar3r", method, SINGULAR_PATH.to_dict(), 3)
    (row,) = H.score_rows("planar3r", method, [SINGULAR_PATH.to_dict()], 3)
    assert single["leakage"] == np.inf and single["singular"]
    assert row["leakage"] == pytest.approx(np.mean(step[1:-2]), rel=1e-12)
    assert row["leakage"] < NEVER_MOVED
    _same({**single, "leakage": row["leakage"]}, row)
    assert H.check_unit({**row, "key": "k"})


def test_blend_rows_run_as_one_compiled_vector_env_equal_to_score_unit(shifted3r, monkeypatch):
    """The held-out blends' paths are the rows of one vector env on the compiled engine (as
    every other method), with per-row constant actions, and equal the single path envs."""
    from ikgym.benchmarks.paths import batch

    made = []

    def spy(robot, rows, *args, **kwargs):
        env = real(robot, rows, *args, **kwargs)
        made.append((rows, env.engine))
        return env

    real = batch.make_vector_env
    monkeypatch.setattr(batch, "make_vector_env", spy)
    groups = batch.kind_groups(shifted3r)
    paths = [shifted3r[i] for i in max(groups.values(), key=len)][:4]  # one kind: one env
    assert len(paths) >= 3
    for alpha in (0.25, 0.75):
        method = H.HeldoutMethod(f"blend-{alpha:g}", "blend", "blend", alpha=alpha)
        made.clear()
        rows = H.score_rows("planar3r", method, [p.to_dict() for p in paths], 3)
        assert made == [(len(paths), "numba")]
        for p, row in zip(paths, rows, strict=True):
            _same(H.score_unit("planar3r", method, p.to_dict(), 3), row)
