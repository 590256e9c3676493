"""Hostile inputs to the Ritz fit (``fit``, ``ikgym fit``) and to the executor arguments: each is
a ValueError in one line that says what to change (exit 2 on the command line), never a silent
wrong result, a traceback or a run without a bound."""

from __future__ import annotations

import argparse
import math
import re
import socket
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ikgym.benchmarks import executors
from ikgym.benchmarks.arguments import bounded, folder, integer, number, seed_list
from ikgym.benchmarks.cli import main
from ikgym.fitting import Box, Fourier, Linear, Polynomial, fit, gauss_legendre, ritz
from ikgym.fitting.bases import MAX_FUNCTIONS
from ikgym.robots import PlanarArm, planar3r

R3 = planar3r()
R4 = PlanarArm((1.0,) * 4, (1.0,) * 4)  # s = 2: the invariant functional, with its alignment
ARM6 = PlanarArm((1.0,) * 6, (1.0,) * 6)


def one_line(capsys, argv) -> str:
    """stderr of ``ikgym argv`` that exits 2 with one line and prints nothing on stdout."""
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2 and out == "", err
    assert err.count("\n") == 1 and "Traceback" not in err
    return err


def no_solve(*args, **kwargs):
    raise AssertionError("the fit started a solve before refusing")


# -- 1. points the rule cannot honour -------------------------------------------------------------

@pytest.mark.parametrize("rule,least,nodes", [("gauss", 28, 64), ("sobol", 6, 8),
                                              ("duffy", 55, 128)])
def test_too_few_points_are_refused_with_the_least_that_works(rule, least, nodes):
    """--points 3 was run on a rule of 16 nodes whose coarser companion (2 nodes) could not
    determine the 3 coefficients: quadrature error inf, converged, exit 0."""
    with pytest.raises(ValueError, match=rf"ask for at least {least} points \(a rule of "
                                         rf"{nodes} nodes\)"):
        fit(R3, points=3, rule=rule)
    with pytest.raises(ValueError, match=f"ask for at least {least} points"):
        fit(R3, points=least - 1, rule=rule)
    report = fit(R3, points=least, rule=rule)
    assert report.points == nodes and np.isfinite(report.quadrature_error)


@settings(max_examples=40, deadline=None)
@given(points=st.integers(1, 100) | st.integers(100, 1000),
       rule=st.sampled_from(["gauss", "sobol", "duffy"]),
       basis=st.sampled_from([Linear(3), Polynomial(3, 2), Fourier(3, 1)]))
def test_a_fit_with_points_has_a_finite_quadrature_error_or_is_refused(points, rule, basis):
    try:
        report = fit(R3, basis, points=points, rule=rule)
    except ValueError as err:
        assert "\n" not in str(err)
        return
    assert report.points >= points  # the rule rounds up, and the report says to what
    assert np.isfinite(report.quadrature_error) and np.isfinite(report.error)


def least_points(basis, rule) -> int:
    with pytest.raises(ValueError, match=r"ask for at least (\d+) points") as info:
        fit(R3, basis, points=1, rule=rule)
    return int(re.search(r"at least (\d+) points", str(info.value)).group(1))


@settings(max_examples=25, deadline=None)
@given(basis=st.sampled_from([Linear(3), Polynomial(3, 2), Polynomial(3, 4), Fourier(3, 1),
                              Fourier(3, 2)]),
       rule=st.sampled_from(["gauss", "sobol", "duffy"]), extra=st.integers(0, 300))
def test_the_least_points_named_and_more_give_a_fit(basis, rule, extra):
    """Fourier(3, 2) on 3 Gauss nodes per axis: Q singular, "use a smaller basis"."""
    report = fit(R3, basis, points=least_points(basis, rule) + extra, rule=rule)
    assert np.isfinite(report.quadrature_error) and np.isfinite(report.error)


def test_a_tensor_rule_has_the_nodes_per_axis_the_basis_needs():
    """1, cos q_j, sin q_j, cos 2 q_j, sin 2 q_j: 5 nodes per axis, in every rule of a fit."""
    with pytest.raises(ValueError, match=r"and 5 per axis .* at least 217 points"):
        fit(R3, Fourier(3, 2), points=125, rule="gauss")
    assert fit(R3, "fourier", degree=2).converged  # the refinement began at 3 per axis


def test_the_command_line_refuses_points_3_in_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "ikgym", "fit", "--points", "3"], cwd=tmp_path,
                          capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.startswith("ikgym fit: error: too few quadrature points")
    assert proc.stderr.count("\n") == 1 and "ask for at least 55 points" in proc.stderr


def test_the_panda_with_three_gauss_points_is_refused():
    pytest.importorskip("pinocchio")
    from ikgym.robots import panda

    with pytest.raises(ValueError, match=r"at least 2188 points \(a rule of 16384 nodes\)"):
        fit(panda(), points=3, rule="gauss")


def test_a_refinement_without_two_rules_is_refused():
    """max_points = 100 leaves the Duffy refinement one rule (54 nodes): no error estimate."""
    with pytest.raises(ValueError, match="needs two; raise max_points"):
        fit(R3, max_points=100)


# -- 2. degenerate regions ------------------------------------------------------------------------

@pytest.mark.parametrize("lo,hi,joint", [
    ((0.0, 0.0, 0.0), (1e-15, 1e-15, 1e-15), 1),
    ((0.0, 0.0, 0.0), (1.0, 1e-15, 1.0), 2),
    ((0.0, 0.0, 1e6), (1.0, 1.0, 1e6 + 1e-7), 3),  # relative: 1e-13 of the bound
    ((0.5, 0.5, 0.5), (0.5 + 1e-8, 1.0, 1.0), 1),
])
def test_degenerate_regions_are_refused(lo, hi, joint):
    with pytest.raises(ValueError, match=rf"region is degenerate on joint {joint}: .* narrower "
                                         rf"than sqrt\(eps\) x max\(1, \|lo\|, \|hi\|\)"):
        Box(lo, hi)


@settings(max_examples=200, deadline=None)
@given(lo=st.floats(-1e3, 1e3), log_width=st.floats(-17, 1), per_axis=st.integers(1, 30))
def test_an_accepted_region_gives_distinct_nodes_inside_it(lo, log_width, per_axis):
    try:
        box = Box((lo,), (lo + 10**log_width,))
    except ValueError as err:
        assert "degenerate" in str(err) or "inverted" in str(err)
        return
    x = gauss_legendre(box, per_axis)[0][:, 0]
    assert np.all(np.diff(x) > 0) and lo < x[0] and x[-1] < box.hi[0]


def test_bounds_beyond_float_resolution_are_refused():
    with pytest.raises(ValueError, match="region bound on joint 2 is too large"):
        Box((0.0, 0.0), (1.0, 1e200))  # M(q) came out indefinite: a misleading error
    with pytest.raises(ValueError, match="region volume overflows"):
        Box((0.0,) * 40, (6e7,) * 40)


@pytest.mark.parametrize("region,joint", [("0:1e-15,0:1e-15,0:1e-15", 1),
                                          ("0:1,0:1e-15,0:1", 2)])
def test_the_command_line_refuses_a_degenerate_region(capsys, region, joint):
    err = one_line(capsys, ["fit", "--region", region])
    assert f"region is degenerate on joint {joint}" in err and "widen" in err


# -- 3. bounded work ------------------------------------------------------------------------------

@pytest.mark.parametrize("argv", [
    ["--basis", "polynomial", "--degree", "6", "--points", "4096"],  # p = 923: ran past minutes
    ["--basis", "polynomial", "--degree", "6"],
    ["--basis", "fourier", "--degree", "80", "--points", "4096"],  # p = 966
])
def test_an_unbounded_fit_is_refused_before_any_work(capsys, monkeypatch, argv):
    monkeypatch.setattr(ritz, "_solve", no_solve)
    err = one_line(capsys, ["fit", "--robot", "planar", "--lengths", "1,1,1,1,1,1", *argv])
    assert "multiply-adds" in err and "more than the bound of 1e+11" in err
    assert err.rstrip().endswith("lower the degree")


@pytest.mark.parametrize("points", [None, 2000])
def test_a_basis_too_large_for_the_memory_says_lower_the_degree(monkeypatch, points):
    """p = 9879: 2000 points were refused with "ask for fewer points", which cannot help."""
    monkeypatch.setattr(ritz, "_solve", no_solve)
    with pytest.raises(ValueError, match="too large for the memory: .*; lower the degree$"):
        fit(R3, Polynomial(3, 37), points=points)


def test_the_most_points_the_refusal_names_fit_the_bound(monkeypatch):
    monkeypatch.setattr(ritz, "_solve", no_solve)
    with pytest.raises(ValueError, match=r"ask for at most (\d+) points") as info:
        fit(ARM6, "polynomial", degree=5, points=4096)
    most = int(re.search(r"at most (\d+) points", str(info.value)).group(1))
    basis = Polynomial(6, 5)
    plan = ritz._plan("sobol", ARM6, basis, most, 200_000, 1, True, ritz.MAX_WORK)
    assert sum(w for *_, w in plan) <= ritz.MAX_WORK
    with pytest.raises(ValueError, match="multiply-adds"):
        ritz._plan("sobol", ARM6, basis, most + 1, 200_000, 1, True, ritz.MAX_WORK)


def test_a_refinement_stops_at_the_work_bound_and_says_so(monkeypatch):
    solved = []
    solve = ritz._solve

    def counting(basis, robot, nodes, *args, **kwargs):
        solved.append(len(nodes))
        return solve(basis, robot, nodes, *args, **kwargs)

    monkeypatch.setattr(ritz, "_solve", counting)
    work = [ritz.rule_work(3, 3, 1, 2 * k**3, False) for k in (3, 4, 5, 6)]  # Duffy, d = 2
    bound = sum(work[:3]) + 1
    with pytest.warns(RuntimeWarning, match="stopped by max_work"):
        report = fit(R3, tol=1e-15, max_work=bound)
    assert not report.converged and solved == [54, 128, 250]
    assert sum(ritz.rule_work(3, 3, 1, n, False) for n in solved) <= bound


def test_the_progress_bar_advances_through_the_alignment(monkeypatch):
    """The bar counted rules (two for --points): a fit of minutes showed 0/2, then 1/2."""
    bars = []

    class Bar:
        def __init__(self, iterable=None, total=None, **kwargs):
            self.iterable, self.total, self.updates = iterable, total, []
            bars.append(self)

        def __iter__(self):
            return iter(self.iterable)

        def update(self, n=1):
            self.updates.append(n)

        def set_postfix_str(self, text):
            pass

        def close(self):
            pass

    monkeypatch.setattr("tqdm.auto.tqdm", Bar)  # the fit imports its bar from there
    fit(R4, points=6**4, rule="gauss", progress=True)
    (bar,) = bars
    assert len(bar.updates) > 10  # two rules, and every alignment step (~25-40 a rule) moves it
    assert 0 < sum(bar.updates) <= bar.total


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 14), degree=st.integers(1, 8))
def test_the_polynomial_basis_has_binomial_size_without_enumerating_degree_powers(n, degree):
    """p = C(n + d, d) - 1 and one row per monomial: (d + 1)^n tuples were enumerated (and
    refused past 10^7, e.g. degree 3 in 12 joints, p = 454)."""
    p = math.comb(n + degree, degree) - 1
    if p > MAX_FUNCTIONS:
        with pytest.raises(ValueError, match="lower the degree"):
            Polynomial(n, degree)
        return
    basis = Polynomial(n, degree)
    E = basis.exponents
    assert basis.p == p and E.shape == (p, n)
    assert len({tuple(row) for row in E}) == p and set(E.sum(axis=1)) == set(range(1, degree + 1))


@given(n=st.integers(1, 8), order=st.integers(1, 6))
def test_the_fourier_basis_has_size_n_times_2_order_plus_1(n, order):
    basis = Fourier(n, order)
    q = np.linspace(0.1, 1.0, n)
    assert basis.p == n * (2 * order + 1) == basis.values(q).shape[-1]
    assert basis.jacobian(q).shape == (basis.p, n)


# -- 4. the Ray address and the other numbers typed on the command line -------------------------

@pytest.fixture
def dialled(monkeypatch):
    calls = []

    def connect(address, *args, **kwargs):
        calls.append(address)
        raise OSError("refused")

    monkeypatch.setattr(socket, "create_connection", connect)
    return calls


@pytest.mark.parametrize("address,part", [
    ("127.0.0.1:６３７９", "port"),  # fullwidth: int() gives 6379
    ("127.0.0.1:𝟏", "port"),  # mathematical bold: int() gives 1
    ("127.0.0.1:٣", "port"),
    ("127.0.0.1:¹", "port"),  # isdigit, but int() raises
    ("ray://127.0.0.1:６３７９", "port"),
    ("127.0.0.1:0", "port"),
    ("127.0.0.1:65536", "port"),  # OverflowError from the socket
    ("127.0.0.1: 6379", "port"),
    ("ｌocalhost:6379", "host"),  # IDNA maps it to localhost
    ("127.0.0.１:6379", "host"),
    ("::1:6379", "host"),  # IPv6 without brackets is ambiguous
])
def test_a_ray_address_is_ascii_or_refused_before_dialling(dialled, address, part):
    with pytest.raises(ValueError, match=f"the {part} .* ASCII"):
        executors.probe(address)
    assert dialled == []


@pytest.mark.parametrize("address,target", [
    ("127.0.0.1:6379", ("127.0.0.1", 6379)),
    ("ray://head-1.example.org:10001", ("head-1.example.org", 10001)),
    ("[::1]:6379", ("::1", 6379)),
])
def test_an_ascii_address_is_dialled_as_written(dialled, address, target):
    with pytest.raises(ConnectionError, match="does not answer"):
        executors.probe(address)
    assert dialled == [target]


@given(port=st.text(st.characters(categories=["Nd"]), min_size=1, max_size=5).filter(
    lambda t: not t.isascii()))
def test_a_port_with_any_non_ascii_digit_is_refused(port):
    with pytest.raises(ValueError, match="ASCII digits"):
        executors.host_port(f"127.0.0.1:{port}")


def test_auto_resolving_to_a_non_ascii_address_names_where_it_came_from(dialled, monkeypatch):
    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:６３７９")
    with pytest.raises(ValueError, match=r"'auto' resolves to .*RAY_ADDRESS.*ASCII digits"):
        executors.probe("auto")
    assert dialled == []


def test_the_bench_refuses_a_fullwidth_port_in_one_line(capsys, tmp_path):
    pytest.importorskip("ray")
    err = one_line(capsys, ["bench", "--quick", "--robot", "planar3r", "--methods", "pinv",
                            "--out", str(tmp_path), "--executor", "ray",
                            "--address", "127.0.0.1:６３７９"])
    assert "the port '６３７９' must be a number in [1, 65535] in ASCII digits" in err
    assert not (tmp_path / "leaderboard.json").exists()


@given(st.text(st.characters(categories=["Nd"]) | st.sampled_from("0123456789+-.e,"),
               min_size=1, max_size=12).filter(lambda t: not t.isascii()))
def test_the_number_types_take_ascii_digits_only(text):
    """A guard (these held): [0-9], not \\d or int()'s Unicode digits."""
    for parse in (integer, number, bounded(0, 10**9)):
        with pytest.raises(argparse.ArgumentTypeError):
            parse(text)
    with pytest.raises(ValueError, match="ASCII digits"):
        seed_list(text)


def test_more_digits_than_any_size_are_one_clear_error():
    """int() refuses 4301 digits with a hint about sys.set_int_max_str_digits."""
    with pytest.raises(argparse.ArgumentTypeError, match="more than 20 digits"):
        integer("9" * 5000)
    with pytest.raises(ValueError, match=r"must be in \[0, 2\^32 - 1\]"):
        seed_list("9" * 5000)


def test_an_out_folder_with_a_c1_control_character_is_refused():
    with pytest.raises(argparse.ArgumentTypeError, match="control characters"):
        folder("results\x9b2J")  # U+009B: CSI on terminals that take 8-bit controls


def test_workers_must_be_a_positive_integer():
    for workers in (float("inf"), float("nan"), True, 0):
        with pytest.raises(ValueError, match="workers must be a positive integer"):
            executors.make_executor("local", workers)


# -- further hostile fit arguments ---------------------------------------------------------------

@pytest.mark.parametrize("kwargs,message", [
    ({"tol": float("inf")}, "tol must be positive and finite"),
    ({"tol": "1e-3"}, "tol must be positive and finite"),  # a TypeError from '<'
    ({"max_points": float("inf")}, "max_points must be a positive integer"),
    ({"points": float("nan")}, "points must be a positive integer"),
    ({"rcond": float("nan")}, r"rcond must be in \(0, 1\)"),
    ({"rcond": 0.0}, r"rcond must be in \(0, 1\)"),
    ({"rcond": 2.0}, r"rcond must be in \(0, 1\)"),
    ({"rcond": 0.999}, "near-singular .* at every probe of the region"),
    ({"max_work": float("nan")}, "max_work must be positive and finite"),
    ({"basis": "b" * 100_000}, "unknown basis 'bbb"),
    ({"rule": "r" * 100_000}, "unknown quadrature rule 'rrr"),
    ({"orientation": "o" * 100_000}, "unknown orientation 'ooo"),
])
def test_bad_fit_arguments_are_short_value_errors(kwargs, message):
    with pytest.raises(ValueError, match=message) as info:
        fit(R3, **kwargs)
    assert len(str(info.value)) < 400 and "\n" not in str(info.value)


def test_a_region_that_is_not_a_box_is_a_type_error():
    with pytest.raises(TypeError, match="region must be a Box"):
        fit(R3, region=[(0.0, 1.0)] * 3)


def test_echelon_for_s_2_is_refused_before_any_work(monkeypatch):
    monkeypatch.setattr(ritz, "_solve", no_solve)
    with pytest.raises(ValueError, match="defined for s = 1, got s = 2"):
        fit(R4, points=2, rule="gauss", orientation="echelon")
