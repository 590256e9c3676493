"""The method protocol as an outside user meets it (``ikgym.benchmarks.protocol``).

The methods are those of ``tests/fixtures/outside_methods.py``: numpy only, no ikgym, as a user
of the benchmark would write them. What is checked:

1. the env's pinv law written outside gives the built-in ``pinv`` row's figures on every scenario
   of the 3R and the PUMA (the runner is the envs' own integrator, reference and figures);
2. a hostile method (raises, NaN, wrong shape, not numbers, sleeps past its limit) is a failure
   figure naming the reason and the time, never an exception; one without a name is refused;
3. a method with neither torque nor right_inverse is "not applicable" on the hold;
4. a discrete-time method (``velocity(..., dt)``) runs the kinematic scenarios and closed paths;
5. ``evaluate`` on the held-out suite reproduces the published pinv units, and its results
   survive a save and load;
6. ``Results.load`` refuses hostile files with a ValueError;
7. ``--method module:attribute`` specs, and 8. entry-point plugins.

Some tests are the reproducers of bugs found while writing them (fixed since).
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import signal
import sys
import threading
import time
from importlib.metadata import EntryPoint
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ikgym.benchmarks.methods import BASELINES, ProtocolRow, load_spec
from ikgym.benchmarks.protocol import registry
from ikgym.benchmarks.protocol.endpoints import failed, path_summary, stopped
from ikgym.benchmarks.protocol.method import MethodInverse
from ikgym.benchmarks.protocol.registry import plugin_rows, run_unit, spec_row
from ikgym.benchmarks.protocol.results import SCHEMA, Results, evaluate
from ikgym.benchmarks.protocol.runner import run_method, run_path
from ikgym.benchmarks.protocol.suites import get_suite
from ikgym.benchmarks.scenarios import paper_start, run_scenario
from ikgym.robots import make_robot

FIXTURES = Path(__file__).parent / "fixtures"
PUBLISHED = Path(__file__).parents[1] / "docs" / "results" / "heldout.json"


def load_outside():
    """``outside_methods`` loaded from its file, without touching sys.path or sys.modules (the
    spec and plugin tests import it the way ikgym does, through sys.path)."""
    spec = importlib.util.spec_from_file_location("outside_methods_direct",
                                                  FIXTURES / "outside_methods.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


om = load_outside()

#: every scenario per robot (the pymunk hold is the 3R's only)
SCENARIOS = {"planar3r": ("ik", "cycle", "hold", "hold-pymunk"),
             "puma560": ("ik", "cycle", "hold")}
CASES = [(robot, s) for robot, scenarios in SCENARIOS.items() for s in scenarios]


@pytest.fixture(scope="module")
def heldout_path():
    """The first path of the held-out ``model`` set of the 3R (drawn again, sha256 checked)."""
    return get_suite("heldout-v1").sets[0].paths("planar3r")[0]


@pytest.fixture
def on_path(monkeypatch):
    """tests/fixtures on sys.path, and ``outside_methods`` imported afresh from there."""
    monkeypatch.syspath_prepend(str(FIXTURES))
    monkeypatch.delitem(sys.modules, "outside_methods", raising=False)


def assert_same_figures(ours: dict, theirs: dict) -> None:
    """The same keys apart from ``*_engine``, every float to rtol 1e-9, the rest equal."""
    strip = {k for k in ours.keys() | theirs.keys() if k.endswith("_engine")}
    assert ours.keys() - strip == theirs.keys() - strip
    for k in ours.keys() - strip:
        a, b = ours[k], theirs[k]
        if isinstance(a, float) or isinstance(b, float):
            assert a == pytest.approx(b, rel=1e-9, abs=1e-12), k
        else:
            assert a == b, k


def test_the_outside_module_imports_numpy_only():
    import ast

    tree = ast.parse((FIXTURES / "outside_methods.py").read_text())
    imported = {alias.name.split(".")[0] for node in ast.walk(tree)
                if isinstance(node, ast.Import) for alias in node.names}
    imported |= {node.module.split(".")[0] for node in ast.walk(tree)
                 if isinstance(node, ast.ImportFrom) and node.module}
    assert imported <= {"__future__", "numpy", "time"}, imported


# -- 1. the outside pinv is the built-in pinv ---------------------------------------------------
@pytest.mark.parametrize(("robot", "scenario"), CASES)
def test_outside_pinv_gives_the_builtin_pinv_row(robot, scenario):
    ours, trace = run_method(om.Pinv(), scenario, robot, quick=True, cycles=2)
    theirs, _ = run_scenario(scenario, robot, BASELINES["pinv"], None, True, 2, 0)
    assert not any(k.endswith(("_failed", "_not_applicable")) for k in ours), ours
    assert ours[f"{scenario}_engine"] == "numpy"  # an outside method runs on the numpy path
    assert trace is not None and trace.t.size > 1
    assert_same_figures(ours, theirs)


# -- 2. hostile methods are failure figures -----------------------------------------------------
HOSTILE = [  # (class, what the failure says)
    (om.Raises, "ZeroDivisionError: outside method gave up after"),
    (om.ReturnsNaN, "non-finite"),
    (om.WrongShape, "shape"),
    (om.NotNumbers, "not numbers"),
]


@pytest.mark.parametrize(("cls", "says"), HOSTILE, ids=lambda x: getattr(x, "__name__", ""))
@pytest.mark.parametrize("where", ["velocity", "right_inverse"])
@pytest.mark.parametrize("k", [0, 20])
def test_hostile_method_is_a_failure_figure(cls, says, where, k):
    scenario = "hold" if where == "right_inverse" else "ik"
    out, trace = run_method(cls(k, where), scenario, "planar3r", quick=True, cycles=2)
    reason = out[f"{scenario}_failed"]
    assert says in reason and reason.startswith(where) and "at t = " in reason
    assert "\n" not in reason
    if k == 0:
        assert reason.endswith("at t = 0 s")
    else:  # it ran some steps: their figures are kept, the failure says when it stopped
        assert trace is not None and trace.terminated and 1 < trace.t.size
        assert not reason.endswith("at t = 0 s")
        assert float(reason.rsplit("at t = ", 1)[1].removesuffix(" s")) == pytest.approx(
            trace.t[-1], abs=1e-3)


def test_a_failing_reset_is_a_failure_figure():
    out, trace = run_method(om.ResetRaises(), "cycle", "planar3r", quick=True, cycles=2)
    assert trace is None
    assert out == {"cycle_failed": "reset raised \"KeyError: 'no such robot in my tables'\" "
                                   "at t = 0 s"}


@pytest.mark.parametrize("scenario", ["ik", "hold"])
def test_a_method_past_its_time_limit_is_stopped(scenario):
    before = signal.getsignal(signal.SIGALRM)
    t0 = time.monotonic()
    out, _ = run_method(om.Sleeps(60.0), scenario, "planar3r", quick=True, cycles=2, limit=1.0)
    assert time.monotonic() - t0 < 5.0
    assert "time limit" in out[f"{scenario}_failed"]
    # the alarm is disarmed and the handler the caller had is back
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
    assert signal.getsignal(signal.SIGALRM) is before


@pytest.mark.parametrize("limit", [math.inf, -5.0])
def test_an_unbounded_or_negative_limit_runs_or_is_a_valueerror(limit):
    try:
        out, _ = run_method(om.Pinv(), "ik", "planar3r", quick=True, cycles=2, limit=limit)
    except ValueError as err:
        assert "limit" in str(err)
    else:
        assert "final_error" in out


def test_the_time_limit_holds_outside_the_main_thread():
    """No SIGALRM there: the deadline is checked after every call of the method."""
    box = {}
    worker = threading.Thread(target=lambda: box.update(out=run_method(
        om.Sleeps(0.3), "ik", "planar3r", quick=True, cycles=2, limit=0.5)[0]), daemon=True)
    worker.start()
    worker.join(10.0)
    assert not worker.is_alive()
    assert "time limit" in box["out"]["ik_failed"]


@pytest.mark.parametrize("call", [
    lambda m: run_method(m, "ik", "planar3r", quick=True, cycles=2),
    lambda m: run_path(m, "planar3r", None, 1),  # refused before the path is looked at
    lambda m: evaluate(m, "paper-quick-v1", "planar3r"),
    lambda m: MethodInverse(m, make_robot("planar3r")),
], ids=["run_method", "run_path", "evaluate", "MethodInverse"])
def test_a_method_without_a_name_is_refused(call):
    with pytest.raises(ValueError, match="a method needs a name"):
        call(om.NoName())


@given(st.one_of(st.none(), st.integers(), st.text(max_size=100)))
def test_a_name_is_a_printable_string(name):
    method = om.Pinv()
    method.name = name
    ok = isinstance(name, str) and 0 < len(name) <= 80 and name.isprintable() \
        and name == name.strip() and bool(name.strip())
    if ok:
        MethodInverse(method, make_robot("planar3r"))
    else:
        with pytest.raises(ValueError, match="a method needs a name"):
            MethodInverse(method, make_robot("planar3r"))


HOSTILE_PATH = [(om.Raises(20), "ZeroDivisionError"), (om.ReturnsNaN(20), "non-finite"),
                (om.WrongShape(0), "shape"), (om.ResetRaises(), "KeyError"),
                (om.Raises(0, "right_inverse"), "right_inverse raised")]


@pytest.mark.parametrize(("method", "says"), HOSTILE_PATH, ids=lambda x: getattr(x, "name", ""))
def test_hostile_method_on_a_path_is_a_failed_unit(method, says, heldout_path):
    unit = run_path(method, "planar3r", heldout_path, 3)
    assert says in unit["failed"] and "at t = " in unit["failed"]
    assert failed(unit) and stopped(unit)
    json.dumps(unit, allow_nan=False)  # a unit is strict JSON as it is


def test_a_path_past_its_time_limit_is_a_failed_unit(heldout_path):
    t0 = time.monotonic()
    unit = run_path(om.Sleeps(60.0), "planar3r", heldout_path, 3, limit=1.0)
    assert time.monotonic() - t0 < 5.0
    assert "time limit" in unit["failed"] and failed(unit)


def test_failed_units_are_counted(heldout_path):
    good = run_path(om.Pinv(), "planar3r", heldout_path, 3)
    bad = run_path(om.Raises(20), "planar3r", heldout_path, 3)
    assert good["failed"] is None and not failed(good) and good["cycles"] == 3
    summary = path_summary([good, bad])
    assert summary["method_failures"] == 1 and summary["failure_rate"] == 0.5
    # the stopped run counts at +inf for the median: it never makes the method look better
    assert summary["leakage_median"] is None
    assert summary["leakage_closed_mean"] == pytest.approx(good["leakage"])


# -- 3. no hold without torque or right_inverse -------------------------------------------------
@pytest.mark.parametrize("scenario", ["hold", "hold-pymunk"])
def test_a_velocity_only_method_does_not_hold(scenario):
    out, trace = run_method(om.VelocityOnly(), scenario, "planar3r", quick=True, cycles=2)
    assert trace is None
    assert set(out) == {f"{scenario}_not_applicable"}
    assert "torque" in out[f"{scenario}_not_applicable"]
    assert "right_inverse" in out[f"{scenario}_not_applicable"]


def test_a_velocity_only_method_runs_the_kinematic_scenarios():
    """Its leakage is probed from velocity: the pinv law's, as the built-in row's."""
    ours, _ = run_method(om.VelocityOnly(), "ik", "planar3r", quick=True, cycles=2)
    theirs, _ = run_scenario("ik", "planar3r", BASELINES["pinv"], None, True, 2, 0)
    assert ours["leakage_mean"] == pytest.approx(theirs["leakage_mean"], rel=1e-6)
    assert ours["final_error"] == pytest.approx(theirs["final_error"], rel=1e-9)


def test_declared_scenarios_are_kept():
    class IkOnly(om.Pinv):
        name = "ik-only"
        scenarios = ("ik",)

    out, trace = run_method(IkOnly(), "cycle", "planar3r", quick=True, cycles=2)
    assert trace is None and out == {"cycle_not_applicable": "the method runs ik only"}
    assert "final_error" in run_method(IkOnly(), "ik", "planar3r", quick=True, cycles=2)[0]


# -- 4. a discrete-time method ------------------------------------------------------------------
@pytest.mark.parametrize("cls", [om.Stepped, om.SteppedWithInverse])
def test_a_discrete_method_runs_the_kinematic_scenarios(cls):
    ik, trace = run_method(cls(), "ik", "planar3r", quick=True, cycles=2)
    assert trace is not None and trace.t.size > 1 and "ik_failed" not in ik
    # q <- q + f(q, y_d, y_d', dt) dt with y_d fixed: the Newton steps q <- q + J^+ (y_d - k(q))
    robot = make_robot("planar3r")
    q, y_d = trace.q[0].copy(), robot.forward(trace.q[-1])
    for k in range(1, 6):
        q = q + np.linalg.pinv(robot.jacobian(q)) @ (y_d - robot.forward(q))
        np.testing.assert_allclose(trace.q[k], q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(trace.t[:3], [0.0, 0.05, 0.1])
    assert ik["final_error"] < 1e-9  # Newton: on the target after a few steps
    assert ik["time_to_1e-3"] <= 0.25
    assert math.isfinite(ik["leakage_mean"]) and ik["leakage_mean"] > 0
    assert "ik_engine" not in ik  # stepped by the runner, not by an env
    cycle, _ = run_method(cls(), "cycle", "planar3r", quick=True, cycles=2)
    assert "cycle_failed" not in cycle
    assert cycle["cycles_completed"] == 2
    # the error after each step toward y_d(t + dt), from the runner's own reference
    q, ref, dt = paper_start("cycle", robot, 2)
    errors = []
    for k in range(1, int(round(ref.duration / dt)) + 1):
        y_d = ref(k * dt)[0]
        q = q + np.linalg.pinv(robot.jacobian(q)) @ (y_d - robot.forward(q))
        errors.append(np.linalg.norm(robot.forward(q) - y_d))
    assert cycle["cycle_tracking_max"] == pytest.approx(max(errors), rel=1e-6)
    assert cycle["cycle_end_task_error"] == pytest.approx(errors[-1], rel=1e-6, abs=1e-12)
    assert math.isfinite(cycle["repeatability_drift_K"])


def test_a_discrete_method_without_a_right_inverse_does_not_hold():
    for scenario in ("hold", "hold-pymunk"):
        out, _ = run_method(om.Stepped(), scenario, "planar3r", quick=True, cycles=2)
        assert set(out) == {f"{scenario}_not_applicable"}


def test_a_discrete_method_with_a_right_inverse_holds():
    """The hold runs the env's torque law with its J#: J^+, the pinv row's hold."""
    ours, _ = run_method(om.SteppedWithInverse(), "hold", "planar3r", quick=True, cycles=2)
    theirs, _ = run_scenario("hold", "planar3r", BASELINES["pinv"], None, True, 2, 0)
    assert "hold_failed" not in ours
    assert ours["hold_ee_displacement"] == pytest.approx(theirs["hold_ee_displacement"],
                                                         rel=1e-6)


def test_a_discrete_method_follows_a_closed_path(heldout_path):
    unit = run_path(om.Stepped(), "planar3r", heldout_path, 3)
    assert unit["failed"] is None and unit["cycles"] == 3 and not unit["singular"]
    assert math.isfinite(unit["leakage"]) and math.isfinite(unit["drift_K"])


def test_a_discrete_method_with_a_torque_holds_or_is_not_applicable():
    class SteppedTorque(om.Stepped):
        name = "stepped-torque"

        def torque(self, q, qd, y_d, yd_dot, ydd):
            return self.robot.gravity(q) - 5.0 * qd

    out, _ = run_method(SteppedTorque(), "hold", "planar3r", quick=True, cycles=2)
    assert "hold_failed" not in out, out


def test_an_unknown_scenario_is_refused():
    with pytest.raises(ValueError, match="scenario"):
        run_method(om.Pinv(), "holdd", "planar3r", quick=True, cycles=2)


# -- 5. evaluate on the held-out suite ----------------------------------------------------------
@pytest.fixture(scope="module")
def heldout_results():
    return evaluate(om.Pinv(), "heldout-v1", "planar3r", paths=3, time_limit=60.0)


def test_evaluate_reproduces_the_published_pinv_units(heldout_results):
    published = json.loads(PUBLISHED.read_text())["planar3r"]["sets"]
    res = heldout_results
    assert (res.method, res.suite, res.robot) == ("pinv-outside", "heldout-v1", "planar3r")
    assert set(res.units) == {"model", "shifted"}
    for name, units in res.units.items():
        theirs = published[name]["per_path"]["pinv"][:3]
        assert len(units) == 3
        for ours, pub in zip(units, theirs, strict=True):
            assert ours["failed"] is None
            assert ours["leakage"] == pytest.approx(pub["leakage"], rel=1e-9)
            assert ours["cycles"] == pub["cycles"]
            assert ours["singular"] == pub["singular"]
            assert ours["drift_K"] == pytest.approx(pub["drift_K"], rel=1e-6, abs=1e-12)
        assert res.summary[name] == path_summary(units)
        assert res.summary[name]["paths"] == 3
    assert res.meta["paths"] == 3 and res.meta["suite"]["id"] == "heldout-v1"


def test_results_survive_a_save_and_load(heldout_results, tmp_path):
    path = heldout_results.save(tmp_path / "deep" / "pinv.json")
    assert path.is_file() and path.parent == tmp_path / "deep"
    back = Results.load(path)
    assert back.summary == heldout_results.summary
    assert back.units == heldout_results.units
    assert (back.method, back.suite, back.robot) == ("pinv-outside", "heldout-v1", "planar3r")
    assert back.to_dict() == json.loads(path.read_text())
    assert Results.load(back.save(tmp_path / "again.json")).to_dict() == back.to_dict()


def test_evaluate_on_a_paper_suite_keeps_failures(tmp_path):
    """A method that fails on every scenario still gives results (its failures) that load."""
    res = evaluate(om.Raises(0), "paper-quick-v1", "planar3r", time_limit=30.0)
    assert set(res.units) == set(SCENARIOS["planar3r"])
    assert "ik_failed" in res.summary and "cycle_failed" in res.summary
    assert Results.load(res.save(tmp_path / "r.json")).units == res.units


# -- 6. Results.load refuses hostile files ------------------------------------------------------
UNIT = {"leakage": 1.5, "drift_K": 1e-4, "cycles": 3, "closure_1": 1e-5, "singular": False,
        "margin": None, "leaves_box": False, "z": None, "failed": None, "seconds": 0.1}


def results_dict(**change) -> dict:
    data = {"schema": SCHEMA, "method": "theirs", "suite": "heldout-v1", "robot": "planar3r",
            "summary": {}, "units": {"model": [dict(UNIT)]}, "meta": {}}
    data.update(change)
    return data


def write(tmp_path, data, name="r.json") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def test_a_wellformed_file_loads(tmp_path):
    assert Results.load(write(tmp_path, results_dict())).units == {"model": [UNIT]}
    assert Results.load(write(tmp_path, results_dict(
        suite="paper-quick-v1", units={"ik": {"final_error": 1.0, "ik_failed": "why"}}))).units


@pytest.mark.parametrize(("text", "says"), [
    ("{not json", "is not JSON"),
    ("[1, 2]", "not an ikgym results file"),
    ('"a string"', "not an ikgym results file"),
    (json.dumps(results_dict(schema="ikgym.results/0")), "schema"),
    (json.dumps(results_dict(method=3)), "'method' must be a JSON str"),
    (json.dumps(results_dict(units=[])), "'units' must be a JSON dict"),
    (json.dumps(results_dict()).replace("1.5", "NaN"), "NaN"),
    (json.dumps(results_dict()).replace("1.5", "Infinity"), "Infinity"),
    (json.dumps(results_dict(units={"model": [UNIT] * 65})), "must be a list of 1 to"),
    (json.dumps(results_dict(units={"model": []})), "must be a list of 1 to"),
    (json.dumps(results_dict(units={"other": [UNIT]})), "must be a list of 1 to"),
    (json.dumps(results_dict(units={"model": ["x"]})), "is not a held-out unit"),
    (json.dumps(results_dict(units={"model": [{**UNIT, "leakage": -1.0}]})), "held-out unit"),
    (json.dumps(results_dict(units={"model": [{**UNIT, "leakage": "1"}]})), "held-out unit"),
    (json.dumps(results_dict(units={"model": [{**UNIT, "singular": 0}]})), "held-out unit"),
    (json.dumps(results_dict(units={"model": [{**UNIT, "failed": 1}]})), "held-out unit"),
    (json.dumps(results_dict(suite="paper-quick-v1", units={"ik": {"x": [1]}})),
     "is not a figure"),
    (json.dumps(results_dict(suite="paper-quick-v1", units={"ik": 1.0})), "dict of figures"),
    ("[" * 10_000 + "]" * 10_000, "nested deeper"),
], ids=lambda x: x[:24] if isinstance(x, str) and len(x) > 30 else None)
def test_a_hostile_file_is_refused_naming_it(tmp_path, text, says):
    path = write(tmp_path, text, "hostile.json")
    with pytest.raises(ValueError, match="results file") as err:
        Results.load(path)
    assert says in str(err.value) and "hostile.json" in str(err.value)


@pytest.mark.parametrize(("change", "says"), [
    ({"suite": "paper-v9"}, "unknown suite 'paper-v9'"),
    ({"robot": "panda"}, "unknown robot 'panda'"),  # heldout-v1 has no panda paths
])
def test_an_unknown_suite_or_robot_is_refused(tmp_path, change, says):
    with pytest.raises(ValueError, match=says):
        Results.load(write(tmp_path, results_dict(**change)))


def test_an_unknown_suite_names_the_file(tmp_path):
    with pytest.raises(ValueError, match="hostile.json"):
        Results.load(write(tmp_path, results_dict(suite="paper-v9"), "hostile.json"))


def test_a_huge_file_is_refused_unread(tmp_path):
    path = tmp_path / "huge.json"
    with open(path, "wb") as f:
        f.truncate(20 << 20)  # sparse: 20 MiB of zeros, no disk
    with pytest.raises(ValueError, match="larger than 16 MiB"):
        Results.load(path)


@pytest.mark.parametrize("kind", ["fifo", "directory", "missing"])
def test_a_file_that_is_no_regular_file_is_refused_without_blocking(tmp_path, kind):
    path = tmp_path / "special.json"
    if kind == "fifo":
        os.mkfifo(path)  # no writer: an open for reading without O_NONBLOCK would wait forever
    elif kind == "directory":
        path.mkdir()
    box = {}

    def load():
        try:
            Results.load(path)
        except ValueError as err:
            box["err"] = str(err)

    worker = threading.Thread(target=load, daemon=True)
    worker.start()
    worker.join(5.0)
    assert not worker.is_alive(), "Results.load blocked"
    assert ("unreadable" if kind == "missing" else "not a regular file") in box["err"]


JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False)
                    | st.text(max_size=8),
                    lambda inner: st.lists(inner, max_size=4)
                    | st.dictionaries(st.text(max_size=8), inner, max_size=4), max_leaves=12)


@settings(suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(field=st.sampled_from(["units", "unit", "figures", "summary", "meta", "top"]), value=JSON)
def test_any_json_loads_or_is_a_valueerror(tmp_path, field, value):
    """Whatever a file holds where: Results or a ValueError, and what loads is what was there."""
    if field == "unit":
        data = results_dict(units={"model": [value]})
    elif field == "figures":
        data = results_dict(suite="paper-quick-v1", units={"ik": value})
    elif field == "top":
        data = value
    else:
        data = results_dict(**{field: value})
    path = write(tmp_path, data)
    try:
        back = Results.load(path)
    except ValueError as err:
        assert "results file" in str(err) or "unknown" in str(err)
        return
    assert back.to_dict() == json.loads(path.read_text())


# -- 7. --method module:attribute ---------------------------------------------------------------
def test_a_class_spec_is_a_row(on_path):
    row = spec_row("outside_methods:Pinv")
    assert isinstance(row, ProtocolRow)
    assert (row.name, row.spec, row.scenarios) == ("pinv-outside", "outside_methods:Pinv", None)
    method = row.make()
    assert type(method).__name__ == "Pinv" and type(method).__module__ == "outside_methods"
    assert method is not row.make()  # each unit makes its own


def test_a_factory_spec_is_a_row(on_path):
    method = load_spec("outside_methods:make_dls")
    assert type(method).__name__ == "DlsPosture" and method.damping == 0.02
    assert spec_row("outside_methods:make_dls").name == "dls-posture"
    out, _ = run_method(method, "cycle", "planar3r", quick=True, cycles=2)
    assert out["cycles_completed"] == 2 and "cycle_failed" not in out


def test_declared_scenarios_reach_the_row(on_path, monkeypatch):
    import outside_methods

    monkeypatch.setattr(outside_methods.Pinv, "scenarios", ("ik", "cycle"), raising=False)
    assert spec_row("outside_methods:Pinv").scenarios == ("ik", "cycle")


@pytest.mark.parametrize(("spec", "says"), [
    ("nocolon", "must be module:attribute"),
    (":Pinv", "must be module:attribute"),
    ("outside_methods:", "must be module:attribute"),
    ("outside methods:Pinv", "must be module:attribute"),
    ("no_such_module:x", "cannot import 'no_such_module'"),
    ("outside_methods:missing", "has no attribute 'missing'"),
    ("outside_methods:Pinv.missing", "has no attribute 'missing'"),
    ("outside_methods:make_broken", "RuntimeError: the factory is broken"),
    ("outside_methods:NoVelocity", "has no velocity"),
    ("outside_methods:not_a_method", "a method needs a name"),
    ("outside_methods:NoName", "a method needs a name"),
])
def test_a_bad_spec_is_a_valueerror_naming_it(on_path, spec, says):
    with pytest.raises(ValueError) as err:
        spec_row(spec)
    assert says in str(err.value) and spec in str(err.value)


@pytest.mark.parametrize("source", ['raise RuntimeError("import-time failure")\n', "def f(:\n"])
def test_a_module_that_fails_at_import_is_a_valueerror(tmp_path, monkeypatch, source):
    (tmp_path / "fails_at_import.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "fails_at_import", raising=False)
    with pytest.raises(ValueError, match="fails_at_import"):
        load_spec("fails_at_import:x")


def test_a_string_of_scenarios_is_one_scenario_or_refused(on_path, monkeypatch):
    import outside_methods

    monkeypatch.setattr(outside_methods.Pinv, "scenarios", "ik", raising=False)
    try:
        row = spec_row("outside_methods:Pinv")
    except ValueError:
        return  # refused: fine
    assert row.scenarios == ("ik",)


# -- 8. entry-point plugins ---------------------------------------------------------------------
def test_a_plugin_is_a_row_that_runs(on_path, monkeypatch):
    eps = [EntryPoint(name="theirs", value="outside_methods:Pinv", group=registry.GROUP),
           EntryPoint(name="pinv", value="outside_methods:Pinv", group=registry.GROUP)]
    monkeypatch.setattr(registry, "entry_points",
                        lambda group=None: [ep for ep in eps if ep.group == group])
    rows = plugin_rows()
    assert [r.name for r in rows] == ["theirs"]  # a plugin does not shadow a built-in row
    assert rows[0].spec == "outside_methods:Pinv"
    out, trace = run_unit("ik", "planar3r", rows[0], None, True, 2, 0)
    ref, _ = run_method(om.Pinv(), "ik", "planar3r", quick=True, cycles=2)
    assert trace is not None and out == ref
