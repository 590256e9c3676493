"""Lag or drift: a rest at A after the cycles leaves the K cycles' figures as they were and adds
``repeatability_drift_rest``; the last cycle's own drift is ``repeatability_drift_last``."""

from __future__ import annotations

import pytest

from ikgym.benchmarks.methods import BASELINES
from ikgym.benchmarks.protocol.registry import run_unit
from ikgym.envs import Scenario
from ikgym.robots import make_robot


@pytest.mark.parametrize("rest", [1.0, 3.0, 6.0, -2.0])
def test_a_rest_is_zero_one_or_two_legs(rest):
    with pytest.raises(ValueError, match="rest"):
        Scenario(rest=rest)


@pytest.mark.parametrize("name", ["pinv", "dc", "ej-ritz"])
def test_a_rest_keeps_the_cycles_figures_and_adds_the_rest(name):
    method = BASELINES[name]
    ritz = method.ritz_map(make_robot("planar3r"), 1e-3)
    plain, _ = run_unit("cycle", "planar3r", method, ritz, True, 3, 0)
    rested, trace = run_unit("cycle", "planar3r", method, ritz, True, 3, 0, rest=4.0)
    assert {k: v for k, v in rested.items() if k != "repeatability_drift_rest"} == plain
    assert trace.t[-1] == pytest.approx(3 * 6.0 + 4.0)
    assert plain["repeatability_drift_last"] == pytest.approx(
        float(((trace.q[trace.closure_steps[-1]] - trace.q[trace.closure_steps[-2]]) ** 2)
              .sum() ** 0.5))
    drift, after = plain["repeatability_drift_K"], rested["repeatability_drift_rest"]
    if name == "ej-ritz":  # repeatable: what is left at the end is lag, and the rest removes it
        assert after < 0.5 * drift
    else:  # null-space drift stays where the rest leaves it
        assert after == pytest.approx(drift, rel=1e-3)


def test_a_discrete_time_peer_rests_too():
    pytest.importorskip("mink")
    from ikgym.benchmarks.peers import PEERS

    plain, _ = run_unit("cycle", "planar3r", PEERS["mink"], None, True, 2, 0)
    rested, _ = run_unit("cycle", "planar3r", PEERS["mink"], None, True, 2, 0, rest=4.0)
    assert {k: v for k, v in rested.items() if k != "repeatability_drift_rest"} == plain
    # the posture task's end distance is a lag: the rest at A takes most of it away
    assert rested["repeatability_drift_rest"] < 0.1 * plain["repeatability_drift_K"]
