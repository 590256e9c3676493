"""The peers (mink, pink and their +ritz variants) as bench methods: their rows, their failures,
the joint limits, and the missing extra."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from ikgym.benchmarks.bench import bench, select_methods
from ikgym.benchmarks.methods import BASELINES
from ikgym.benchmarks.peers import PEERS, inner_limit
from ikgym.benchmarks.protocol.registry import run_unit
from ikgym.benchmarks.protocol.runner import run_method
from ikgym.robots import make_robot

pytest.importorskip("pinocchio")
pytest.importorskip("mink")
pytest.importorskip("pink")


@pytest.fixture(scope="module")
def ritz_3r():
    return BASELINES["ej-ritz"].ritz_map(make_robot("planar3r"), 1e-3)


def test_peers_are_methods_of_the_bench():
    names = {m.name for m in select_methods()}
    assert {"mink", "pink", "mink+ritz", "pink+ritz"} <= names


@pytest.mark.parametrize("name", ["mink", "pink", "mink+ritz", "pink+ritz", "mink+nullspace",
                                  "pink+nullspace"])
def test_cycle_row(name, ritz_3r):
    """K = 1 cycle on the 3R: a full row, limits kept; with the map as a constraint h(q) stays
    at h(q0) and the end offset is J^E# of the end's task error (no null-space drift)."""
    method = PEERS[name]
    ritz = ritz_3r if method.inverse == "ej" else None
    out, trace = run_unit("cycle", "planar3r", method, ritz, True, 1, 0)
    assert out["cycles_completed"] == 1 and out["cycle_limits_kept"] is True
    assert "cycle_failed" not in out
    assert out["cycle_tracking_max"] < 5e-3
    assert out["cycle_leakage_mean"] > 0
    if ritz is not None:
        robot = make_robot("planar3r")
        q0, q1 = trace.q[0], trace.q[-1]
        np.testing.assert_allclose(ritz.h(trace.q), ritz.h(q0[None]).repeat(len(trace.q), 0),
                                   atol=1e-12)
        lag = ritz.inverse(robot.jacobian(q1), q1) @ (robot.forward(q1) - robot.forward(q0))
        np.testing.assert_allclose(q1 - q0, lag, rtol=1e-2, atol=1e-9)
        assert out["repeatability_drift_K"] < 1e-3


@pytest.mark.parametrize("library", ["mink", "pink"])
@pytest.mark.parametrize("robot", ["planar3r", "panda"])
def test_the_null_space_posture_leaves_the_frame_task_alone(library, robot):
    """With no limit active the posture in the frame task's null space changes q' only in the
    kernel of J: J q' equals that of the same QP without any posture task."""
    from ikgym.benchmarks.peers import peer_solver
    from ikgym.benchmarks.scenarios import paper_start

    arm = make_robot(robot)
    q0, ref, dt = paper_start("cycle", arm, 1)
    solver = peer_solver(library, arm, dt, q0, None, posture="null-space")
    assert "null-space posture" in repr(solver)
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = q0 + 0.05 * rng.standard_normal(arm.n)
        N = solver.posture.compute_jacobian(type("Q", (), {"q": q}))
        J = arm.jacobian(q)
        np.testing.assert_allclose(J @ N, 0.0, atol=1e-12)
        np.testing.assert_allclose(N @ N, N, atol=1e-12)
        y_d = ref(0.3)[0]
        with_posture = solver.velocity(q, y_d)
        tasks = list(solver.tasks)
        solver.tasks[:] = [t for t in tasks if t is not solver.posture]
        without = solver.velocity(q, y_d)
        solver.tasks[:] = tasks
        # mink's QP separates to rounding; pink's to ~1e-6 (its QP's tolerance)
        np.testing.assert_allclose(J @ with_posture, J @ without, rtol=0, atol=1e-5)
        assert np.linalg.norm(with_posture - without) > 1e-6  # the posture does move q'


def test_a_failing_solver_is_a_row_with_its_failure(monkeypatch, ritz_3r):
    from ikgym.ik.peers import PeerFailure, PeerIK

    calls = {"n": 0}
    velocity = PeerIK.velocity

    def failing(self, q, y_d):
        calls["n"] += 1
        if calls["n"] > 40:
            raise PeerFailure("pink: the QP has no solution (test)")
        return velocity(self, q, y_d)

    monkeypatch.setattr(PeerIK, "velocity", failing)
    out, trace = run_unit("ik", "planar3r", PEERS["pink"], None, True, 1, 0)
    assert "PeerFailure: pink: the QP has no solution (test)" in out["ik_failed"]
    assert trace.terminated and 1 < trace.t.size < 300
    assert "final_error" in out  # the figures of the part that ran


def test_missing_extra_is_one_line_naming_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "mink", None)  # import mink now fails
    monkeypatch.delitem(sys.modules, "ikgym.ik.mink", raising=False)
    out, trace = run_unit("ik", "planar3r", PEERS["mink"], None, True, 1, 0)
    failure = out["ik_failed"]
    assert "MissingExtra: this needs the peers extra" in failure and "\n" not in failure
    assert trace is None and "ik_limits_kept" not in out


def test_bench_shows_the_peer_rows(tmp_path):
    rows, meta = bench("planar3r", ["pinv", "pink", "pink+ritz"], quick=True, out=tmp_path,
                       workers=1, progress=False)
    by = {r["method"]: r for r in rows}
    assert set(by) == {"pinv", "pink", "pink+ritz"}
    assert by["pink+ritz"]["repeatability_drift_K"] < by["pink"]["repeatability_drift_K"]
    assert "hold_ee_displacement" not in by["pink"]  # kinematic scenarios only
    assert "| pink+ritz |" in (tmp_path / "leaderboard.md").read_text()
    with pytest.raises(ValueError, match="no method to run on puma560"):
        bench("puma560", ["mink"], quick=True, out=tmp_path / "p", workers=1, progress=False)


@pytest.mark.parametrize("name", ["mink+ritz", "pink+ritz"])
def test_the_ritz_constraint_keeps_a_limit_the_extended_jacobian_crosses(name, ritz_3r):
    """A joint limit moved inside the EJ's path on the 3R's cycle: RepeatableIK (no limits)
    crosses it; the peer with the map as a constraint keeps it, holds h, and closes the cycle."""
    robot = make_robot("planar3r")
    j, (lo, hi), q = inner_limit(robot, ritz_3r)
    beyond = np.maximum(lo[j] - q[:, j], q[:, j] - hi[j]).max()
    assert beyond > 0.05 and lo[j] < q[0, j] < hi[j]  # the EJ crosses, the start is inside
    out, trace = run_method(PEERS[name].make(ritz_3r, (lo, hi)), "cycle", robot, cycles=2)
    assert "cycle_failed" not in out and out["cycle_limits_kept"] is True
    assert np.all((trace.q[:, j] >= lo[j] - 1e-9) & (trace.q[:, j] <= hi[j] + 1e-9))
    np.testing.assert_allclose(ritz_3r.h(trace.q), ritz_3r.h(trace.q[:1]).repeat(len(trace.q), 0),
                               atol=1e-12)
    assert trace.closures[-1] < 1e-6  # the second cycle closes
