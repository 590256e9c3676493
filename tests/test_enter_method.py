"""A method written outside the package, entered from the command line: ``ikgym bench
--method module:attr`` on paper-quick-v1 and heldout-v1, then ``ikgym compare``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

FIXTURES = Path(__file__).resolve().parent / "fixtures"


def ikgym(*args, cwd):
    env = {**os.environ, "PYTHONPATH": str(FIXTURES), "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-m", "ikgym", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def test_bench_scores_an_outside_method_beside_the_built_in_rows(tmp_path):
    run = ikgym("bench", "--robot", "planar3r", "--quick", "--methods", "pinv",
                "--method", "outside_methods:Pinv", "--out", str(tmp_path), "--workers", "1",
                cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    rows = {r["method"]: r for r in json.loads((tmp_path / "leaderboard.json").read_text())
            ["rows"]}
    assert set(rows) == {"pinv", "pinv-outside"}
    for key in ("final_error", "leakage_mean", "repeatability_drift_K", "hold_ee_displacement"):
        assert rows["pinv-outside"][key] == pytest.approx(rows["pinv"][key], rel=1e-9)
    saved = tmp_path / "pinv-outside.paper-quick-v1.planar3r.json"
    data = json.loads(saved.read_text())
    assert data["suite"] == "paper-quick-v1" and data["method"] == "pinv-outside"
    assert data["units"]["ik"]["final_error"] == rows["pinv"]["final_error"] or \
        data["units"]["ik"]["final_error"] == pytest.approx(rows["pinv"]["final_error"], 1e-9)


def test_heldout_suite_then_compare_with_paired_tests_and_a_plot(tmp_path):
    run = ikgym("bench", "--robot", "planar3r", "--suite", "heldout-v1", "--paths", "6",
                "--method", "outside_methods:Pinv", "--out", str(tmp_path), "--workers", "2",
                cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "pinv-outside on heldout-v1, planar3r" in run.stdout
    saved = tmp_path / "pinv-outside.heldout-v1.planar3r.json"
    shown = ikgym("compare", str(saved), cwd=tmp_path)
    assert shown.returncode == 0, shown.stderr
    assert "## model set" in shown.stdout and "## shifted set" in shown.stdout
    assert "| ej-ritz |" in shown.stdout and "p_sign" in shown.stdout
    assert saved.with_suffix(".png").stat().st_size > 10_000
    as_json = json.loads(ikgym("compare", str(saved), "--json", cwd=tmp_path).stdout)
    pinv = next(r for r in as_json["sets"]["model"] if r["method"] == "pinv")
    assert pinv["vs_mine"]["lower"] == pinv["vs_mine"]["higher"] == 0  # the same runs: ties


def test_bad_entries_are_one_line_errors(tmp_path):
    for args, message in ((["--method", "nocolon"], "must be module:attribute"),
                          (["--method", "no_such_module:x"], "cannot import"),
                          (["--suite", "heldout-v9", "--method", "outside_methods:Pinv"],
                           "unknown suite"),
                          (["--suite", "heldout-v1"], "name the methods")):
        run = ikgym("bench", "--robot", "planar3r", "--out", str(tmp_path), *args, cwd=tmp_path)
        assert run.returncode == 2 and message in run.stderr, (args, run.stderr)
        assert "Traceback" not in run.stderr
    other = tmp_path / "x.json"
    other.write_text('{"schema": "ikgym.results/1", "suite": "paper-v1"}')
    run = ikgym("compare", str(other), cwd=tmp_path)
    assert run.returncode == 2 and "must be a JSON" in run.stderr


def test_built_in_rows_on_heldout_are_the_published_units(tmp_path):
    """The same registry and pool score the built-in inverses on heldout-v1: their units are the
    held-out study's (a closing run reproduces to rounding)."""
    run = ikgym("bench", "--robot", "planar3r", "--suite", "heldout-v1", "--paths", "4",
                "--methods", "pinv,ej-ritz-poly2", "--out", str(tmp_path), cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    published = json.loads((Path(__file__).resolve().parents[1] / "docs" / "results"
                            / "heldout.json").read_text())["planar3r"]["sets"]
    for name in ("pinv", "ej-ritz-poly2"):
        units = json.loads((tmp_path / f"{name}.heldout-v1.planar3r.json").read_text())["units"]
        for set_name in ("model", "shifted"):
            mine = [u["leakage"] for u in units[set_name]]
            theirs = [u["leakage"] for u in published[set_name]["per_path"][name][:4]]
            assert mine == pytest.approx(theirs, rel=1e-9)


def test_residual_policies_and_failing_methods_are_rows(tmp_path):
    """A policy for the envs (inverse + predict) runs in the env as an agent does: the zero
    residual is the ej-ritz row. A policy that returns no action and a method that raises at
    once are rows with their failure; the bench goes on."""
    run = ikgym("bench", "--robot", "planar3r", "--quick", "--methods", "ej-ritz",
                "--method", "outside_methods:ZeroResidual", "--method", "outside_methods:BadPolicy",
                "--method", "outside_methods:ResetRaises", "--out", str(tmp_path),
                "--workers", "2", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    rows = {r["method"]: r for r in json.loads((tmp_path / "leaderboard.json").read_text())
            ["rows"]}
    for key in ("leakage_mean", "repeatability_drift_K", "hold_ee_displacement"):
        assert rows["zero-residual"][key] == rows["ej-ritz"][key]
    assert "not (3,) numbers" in rows["bad-policy"]["ik_failed"]
    assert "reset raised" in rows["reset-raises"]["cycle_failed"]
    assert (tmp_path / "zero-residual.paper-quick-v1.planar3r.json").is_file()
