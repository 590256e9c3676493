"""The label sweep keeps its labels as they finish (a rerun resumes) and draws its file."""

from __future__ import annotations

import json
from concurrent.futures import Future

import pytest

from ikgym.benchmarks.rl import heldout as H
from ikgym.benchmarks.studies import label_sweep as S


class Inline:
    """An executor that runs each job at submit (what run_units needs of one)."""

    def __init__(self):
        self.calls = 0

    def submit(self, fn, *args):
        self.calls += 1
        f: Future = Future()
        f.set_result(fn(*args))
        return f


def test_labels_are_written_as_they_finish_and_a_rerun_computes_none(tmp_path, monkeypatch):
    import numpy as np

    from ikgym.benchmarks.paths.closed import PathSampler

    sampler3r = PathSampler("planar3r", criteria="map")
    monkeypatch.setattr(S, "CHUNK", 2)
    monkeypatch.setattr(H, "label_unit", lambda robot, ritz, kappa, path: {
        "z": [path["q0"][0], 0.0], "seconds": 0.5})
    train = sampler3r.sample(np.random.default_rng(3), 5)
    planner = H.planner_method("planar3r", sampler3r.ritz_map)
    file = tmp_path / "labels-planar3r.json"
    runner = Inline()
    first = S.labels_for("planar3r", train, planner, file, runner, False)
    assert runner.calls == 5 and len(json.loads(file.read_text())) == 5
    assert [u["z"][0] for u in first] == [p.q0[0] for p in train]
    again = S.labels_for("planar3r", train[:3], planner, file, runner, False)
    assert runner.calls == 5 and again == first[:3]  # served from the file


def test_the_figure_draws_every_guarded_model_and_the_planner(tmp_path):
    rows = [{"method": f"amortized-{m}{g}", "model": f"amortized-{m}", "guarded": g != "",
             "labels": n, "paths": n, "label_seconds": 0.3 * n,
             "train_seconds": 0.1, "failure_rate": 0.1, "leakage_median": 1.0 / n}
            for m in ("constant", "knn", "ridge", "mlp", "grad") for g in ("", "+guard")
            for n in (32, 128)]
    data = {"command": "c", "planar3r": {"rows": rows, "planner": {
        "leakage_median": 0.25, "failure_rate": 0.0}}}
    rl = {"planar3r": {"rows": [
        {"method": m, "decisions": d, "seeds": 2, "wall_time_s": w, "leakage_median": 10.0,
         "failure_rate": 0.0} for m, d, w in (
            ("ppo-linear+guard", 1024, 30.0), ("ppo-linear@102400+guard", 102400, 900.0),
            ("ppo-linear@10240+guard", 10240, 300.0), ("ppo-linear@10240-metric", 10240, 9.0),
            ("ppo-linear@10240-metric+guard", 10240, 9.0))]}}
    families = S.rl_families(rl, "planar3r")
    assert [r["decisions"] for r in families["ppo-linear (RL, return)", True]] == [
        1024, 10240, 102400]  # one line over the budgets, in order
    assert len(families["ppo-linear (RL, test score)", True]) == 1
    assert len(families["ppo-linear (RL, test score)", False]) == 1
    figure = S.plot(data, tmp_path / "sweep.png", rl)
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_command_bounds_its_label_counts(capsys):
    for bad in ("0,32", "32,99999", "x"):
        with pytest.raises(SystemExit):
            S.main(["--out", "unused", "--labels", bad])
        assert "--labels" in capsys.readouterr().err


def test_the_rl_budget_study_sums_its_groups_compute_and_refuses_an_empty_folder(tmp_path,
                                                                                  capsys):
    from ikgym.benchmarks.studies import rl_budget as B

    cards = [{"decisions": 10240, "env_steps": 614400, "wall_time_s": w} for w in (80.0, 90.5)]
    assert B.compute_of(cards) == {"seeds": 2, "decisions": 10240, "env_steps": 1228800,
                                   "wall_time_s": 170.5}
    curves = [[[5120, -9.0], [10240, -7.0]], [[5120, -6.0], [10240, -6.5]]]
    for card, curve in zip(cards, curves, strict=True):
        card["learning_curve"] = curve
    assert B.compute_of(cards)["validation_final"] == pytest.approx(-6.75)
    assert B.compute_of(cards)["validation_change"] == pytest.approx((2.0 - 0.5) / 2)
    with pytest.raises(SystemExit):
        B.main(["--agents", str(tmp_path), "--out", str(tmp_path / "out.json")])
    assert "no planar3r path agent" in capsys.readouterr().err
    for robots in ("panda", "planar3r,puma", ""):
        with pytest.raises(SystemExit):
            B.main(["--agents", str(tmp_path), "--out", str(tmp_path / "out.json"),
                    "--robot", robots])
        assert "robots are planar3r, puma560" in capsys.readouterr().err
    assert not (tmp_path / "out.json").exists()


def test_agents_of_two_budgets_are_scored_apart(monkeypatch):
    """Seeds of one name in two budgets' folders (or trained on the plant) are two agents,
    never one overwriting the other's units."""
    from ikgym.benchmarks.rl import heldout as H
    from ikgym.benchmarks.studies import rl_budget as B

    def agents(folder, robot, skipped):
        decisions, _, plant = folder.partition("-")
        card = {"decisions": int(decisions), "env_steps": 1, "wall_time_s": 1.0,
                "weights_sha256": folder, **({"plant": "planar3r-mismatch"} if plant else {})}
        agent = type("A", (), {"card": card, "group": "ppo-linear"})()
        return [H.HeldoutMethod("ppo-linear-s0", "agent", agent=agent)]

    class Scored(Exception):
        """Raised where the units would be computed: the names are what this test checks."""

    seen = []

    def record(runner, jobs, *args):
        seen.extend(job[1][1].name for job in jobs)
        raise Scored

    monkeypatch.setattr(H, "agent_methods", agents)
    monkeypatch.setattr(B, "run_units", record)
    with pytest.raises(Scored):
        B.study("planar3r", ["1024", "10240", "10240-plant"], B.PUBLISHED, 1, False)
    assert seen == ["ppo-linear-s0@1024", "ppo-linear-s0@10240", "ppo-linear-s0@10240-plant"]
