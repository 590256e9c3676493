"""ikgym bench: a quick 3R run reproduces the paper's qualitative results and writes its files."""

import csv
import json
import os

import pytest

from ikgym.benchmarks.cli import main

REQUIRED = ("robot", "method", "final_error", "leakage_mean", "leakage_max",
            "repeatability_drift_1", "repeatability_drift_K", "hold_ee_displacement", "seconds")


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    code = main(["bench", "--quick", "--methods", "pinv,dc,ej-ritz", "--out", str(out)])
    assert code == 0
    rows = json.loads((out / "leaderboard.json").read_text())["rows"]
    return out, {(r["robot"], r["method"]): r for r in rows}


def test_every_output_file_exists_and_parses(quick_run):
    out, rows = quick_run
    data = json.loads((out / "leaderboard.json").read_text())
    assert data["meta"]["version"] and data["meta"]["seed"] == 0 and data["meta"]["quick"]
    for row in data["rows"]:
        assert all(k in row for k in REQUIRED)
    with open(out / "leaderboard.csv") as f:
        assert {r["method"] for r in csv.DictReader(f)} == {"pinv", "dc", "ej-ritz"}
    md = (out / "leaderboard.md").read_text()
    assert "## planar3r" in md and "## puma560" in md and "Pareto" in md
    for robot in ("planar3r", "puma560"):
        for name in ("ik_joints", "ik_leakage", "cycle_joints", "hold"):
            png = out / f"{robot}_{name}.png"
            assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_extended_jacobian_is_repeatable_and_the_others_drift(quick_run):
    _, rows = quick_run
    assert rows["planar3r", "ej-ritz"]["repeatability_drift_K"] < 1e-6
    assert rows["planar3r", "pinv"]["repeatability_drift_K"] > 1e-3
    assert rows["planar3r", "dc"]["repeatability_drift_K"] > 1e-3


def test_extended_jacobian_leaks_well_below_the_pseudo_inverse(quick_run):
    _, rows = quick_run
    for robot in ("planar3r", "puma560"):
        assert rows[robot, "ej-ritz"]["leakage_mean"] < 0.5 * rows[robot, "pinv"]["leakage_mean"]
        assert rows[robot, "dc"]["leakage_mean"] < 1e-20
        assert rows[robot, "dc"]["pareto"] and rows[robot, "ej-ritz"]["pareto"]
        assert not rows[robot, "pinv"]["pareto"]


def test_dynamically_consistent_inverse_holds_the_end_effector(quick_run):
    """3R: DC holds, the others move (with the printed Gamma_0 the 3R's joints leave the fitted
    region, so EJ vs pinv has no stable order there: see the README). PUMA: the paper's order."""
    _, rows = quick_run
    assert rows["planar3r", "dc"]["hold_ee_displacement"] < 1e-4  # RK4 accuracy, h = 5 ms
    assert rows["planar3r", "ej-ritz"]["hold_ee_displacement"] > 1e-3
    assert rows["planar3r", "pinv"]["hold_ee_displacement"] > 1e-3
    puma = {m: rows["puma560", m]["hold_ee_displacement"] for m in ("dc", "ej-ritz", "pinv")}
    assert puma["dc"] < 1e-8 < puma["ej-ritz"] < 0.2 * puma["pinv"]


@pytest.mark.parametrize("args, message", [
    (["--robot", "ur5"], "unknown robot"),
    (["--methods", "pinv,magic"], "unknown method"),
])
def test_bad_input_exits_2_and_leaves_results_untouched(tmp_path, capsys, args, message):
    (tmp_path / "leaderboard.json").write_text("earlier")
    assert main(["bench", "--quick", "--out", str(tmp_path), *args]) == 2
    assert message in capsys.readouterr().err
    assert (tmp_path / "leaderboard.json").read_text() == "earlier"


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write anywhere")
def test_unwritable_output_folder_exits_2(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    assert main(["bench", "--quick", "--out", str(locked / "sub")]) == 2
    assert "not writable" in capsys.readouterr().err


def test_output_path_that_is_a_file_exits_2(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["bench", "--quick", "--robot", "planar3r", "--out", str(target)]) == 2
    assert "not writable" in capsys.readouterr().err


def test_the_bench_runs_the_compiled_engine(quick_run):
    _, rows = quick_run
    for (robot, _), row in rows.items():
        assert row["ik_engine"] == row["cycle_engine"] == row["hold_engine"] == "numba"
        if robot == "planar3r":  # pymunk integrates the torque the kernel computes
            assert row["hold-pymunk_engine"] == "numba"


def test_the_rebaseline_counts_what_moved_and_reads_rounding_zeros_as_equal():
    from ikgym.benchmarks.studies.rebaseline import compare

    def board(**figures):
        return {"rows": [{"robot": "planar3r", "method": m, "mode": "-", "seconds": 1.0,
                          "pareto_front": 1, **f} for m, f in figures.items()]}

    old = board(dc={"leakage_mean": 2e-31, "drift": 0.5}, pinv={"drift": 0.2, "x": 1.0})
    new = board(dc={"leakage_mean": 3e-31, "drift": 0.5 * (1 + 1e-9)},
                pinv={"drift": 0.3}, pink={"drift": 0.1})
    out = compare(old, new)
    assert out["compared"] == 3 and out["moved"] == 3 and out["moved_small"] == 2
    assert out["largest_small_relative"] == pytest.approx(1e-9, rel=1e-3)
    assert {(x["method"], x["figure"]) for x in out["moved_more"]} == {("pinv", "drift"),
                                                                       ("pinv", "x")}
    assert out["rows_only_new"] == ["pink"]
