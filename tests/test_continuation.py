"""The compiled continuations (benchmarks/paths/continuation.py) against their numpy references: the
planner's quasi-static surrogate and the path sampler's model-level check."""

import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ikgym.benchmarks.paths.chart import chart
from ikgym.benchmarks.paths.closed import ClosedPath, PathSampler, follow
from ikgym.benchmarks.paths.planner import plan, quasi_static_leakage
from ikgym.benchmarks.rl.generalize import FIT_TOL
from ikgym.benchmarks.rl.heldout import BASELINES, fitting_box
from ikgym.fitting import AugmentingMap, make_basis
from ikgym.fitting.compiled import augmenting_jacobian, augmenting_values, compiled_basis
from ikgym.robots import make_robot

ROBOTS = ["planar3r", "puma560"]


@functools.cache
def setting(robot: str):
    """The robot, the planner's chart around the linear Ritz map, and four test-distribution
    paths (two of each family)."""
    r = make_robot(robot)
    ritz = BASELINES["ej-ritz"].ritz_map(r, FIT_TOL)
    paths = PathSampler(r, region=fitting_box(robot)).sample(np.random.default_rng(3), 4)
    return r, chart(robot, ritz), paths


def same(kernel, numpy_, rtol=1e-12):
    """Identical inf pattern, and the finite values equal to ``rtol``."""
    np.testing.assert_array_equal(np.isfinite(kernel), np.isfinite(numpy_))
    finite = np.isfinite(numpy_)
    np.testing.assert_allclose(kernel[finite], numpy_[finite], rtol=rtol, atol=0)


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_compiled_surrogate_is_the_numpy_one(robot):
    """The linear Ritz map (z = 0) and random residuals of the planner's chart, at the planner's
    settings (newton 4, stride 4) and the env's every step (newton 3, stride 1)."""
    r, ch, paths = setting(robot)
    z = np.vstack([np.zeros(ch.k), 2 * np.random.default_rng(1).random((40, ch.k)) - 1])
    c = ch.coefficients(z)
    finite = 0
    for path in paths:
        for newton, stride in ((4, 4), (3, 1)):
            fast = quasi_static_leakage(r, ch.ritz, path, c, newton=newton, stride=stride)
            ref = quasi_static_leakage(r, ch.ritz, path, c, newton=newton, stride=stride,
                                       engine="numpy")
            same(fast, ref)
            finite += int(np.isfinite(ref).sum())
    assert 0 < finite < len(paths) * 2 * len(z)  # both feasible and infeasible residuals


@settings(max_examples=25, deadline=None)
@given(robot=st.sampled_from(ROBOTS), i=st.integers(0, 3),
       z=st.lists(st.floats(-1.5, 1.5), min_size=3, max_size=3))
def test_the_compiled_surrogate_is_the_numpy_one_at_any_residual(robot, i, z):
    r, ch, paths = setting(robot)
    c = ch.coefficients(np.array(z[:ch.k]))
    same(quasi_static_leakage(r, ch.ritz, paths[i], c, newton=4, stride=4),
         quasi_static_leakage(r, ch.ritz, paths[i], c, newton=4, stride=4, engine="numpy"))


@pytest.mark.parametrize("basis, degree", [("polynomial", 2), ("fourier", 2)])
def test_the_compiled_basis_is_the_numpy_one(basis, degree):
    b = make_basis(basis, 4, degree)
    rng = np.random.default_rng(0)
    C = rng.normal(size=(b.p, 2))
    codes, E = compiled_basis(b)
    h, Dh = np.empty(2), np.empty((2, 4))
    for q in rng.uniform(-2, 2, (20, 4)):
        augmenting_values(codes, E, C, q, h)
        augmenting_jacobian(codes, E, C, q, Dh)
        np.testing.assert_allclose(h, b.values(q) @ C, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(Dh, C.T @ b.jacobian(q), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("basis", ["polynomial", "fourier"])
def test_the_compiled_surrogate_runs_every_basis(basis):
    r, ch, paths = setting("planar3r")
    b = make_basis(basis, 3, 2)
    rng = np.random.default_rng(2)
    ritz = AugmentingMap(b, np.vstack([ch.ritz.coefficients, np.zeros((b.p - 3, 1))]))
    c = ritz.coefficients + 0.05 * rng.normal(size=(12, b.p, 1))
    same(quasi_static_leakage(r, ritz, paths[0], c, newton=4, stride=4),
         quasi_static_leakage(r, ritz, paths[0], c, newton=4, stride=4, engine="numpy"))


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_planner_chooses_the_numpy_planners_residual(robot):
    """The same L-BFGS-B runs: the surrogate agrees to rounding, so the chosen z does too."""
    r, ch, paths = setting(robot)
    for path in paths[:2]:
        fast = plan(r, ch, path, measure=False)
        ref = plan(r, ch, path, measure=False, engine="numpy")
        np.testing.assert_allclose(fast.z, ref.z, atol=1e-9)
        assert fast.surrogate == pytest.approx(ref.surrogate, rel=1e-12)


def test_an_unknown_engine_is_refused():
    r, ch, paths = setting("planar3r")
    with pytest.raises(ValueError, match="engine must be 'numba' or 'numpy'"):
        quasi_static_leakage(r, ch.ritz, paths[0], ch.ritz.coefficients, engine="jax")


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("criteria, spread", [("model", 0.6), ("model", 0.9), ("map", 0.6)])
def test_the_compiled_check_is_the_numpy_one(robot, criteria, spread):
    """The sampler's check (paths.follow) on raw candidates of every family: the same verdict
    and reason per path, and the same joint path on the ones kept."""
    sampler = PathSampler(robot, spread=spread, families=("triangle", "ellipse", "eight"),
                          criteria=criteria)
    cands = sampler.candidates(np.random.default_rng(7), 48)
    ritz, region = ((None, sampler.limits) if criteria == "model"
                    else (sampler.ritz_map, sampler.region))
    fast = follow(sampler.robot, ritz, cands, region)
    ref = follow(sampler.robot, ritz, cands, region, engine="numpy")
    assert fast.reason == ref.reason
    assert 0 < ref.ok.sum() < len(cands)  # some kept, some refused
    np.testing.assert_allclose(fast.q[ref.ok], ref.q[ref.ok], rtol=0, atol=1e-12)


def test_where_the_kernels_pseudo_inverse_declines_numpy_continues_the_path():
    """The stretched 3R (q = 0) has a rank-deficient J: the kernel's J^T (J J^T)^-1 meets a zero
    pivot, so that path is redone by numpy's SVD pseudo-inverse, with numpy's verdict."""
    r = make_robot("planar3r")
    q0 = np.zeros(3)
    J = r.jacobian(q0)
    path = ClosedPath("ellipse", tuple(q0), (tuple(r.forward(q0)), tuple(J @ [0.2, -0.1, 0.1]),
                                             tuple(J @ [0.0, 0.3, -0.2])))
    good = PathSampler("planar3r").candidates(np.random.default_rng(1), 3)
    fast, ref = (follow(r, None, [path, *good], None, engine=e) for e in ("numba", "numpy"))
    assert fast.reason == ref.reason and fast.reason[0] == "it passes near a singularity of J"
    np.testing.assert_array_equal(fast.q[0], ref.q[0])  # numpy's own path
    np.testing.assert_allclose(fast.q[ref.ok], ref.q[ref.ok], rtol=0, atol=1e-12)
