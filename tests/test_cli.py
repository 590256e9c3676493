"""Tests of the ``ikgym fit`` command line (benchmarks/cli.py)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ikgym.benchmarks.cli import main
from ikgym.fitting import AugmentingMap, Linear

KEYS = {"coefficients", "error", "relative_error", "points", "seconds"}
EQ22 = [0.485, -0.064, 0.107]
EQ24 = [-0.0274, -0.1862, 0.04414, 0.0]


def _reject(constant):
    raise ValueError(f"not strict JSON: {constant}")


def strict_json(text: str):
    """One JSON object, rejecting NaN / Infinity (which are not JSON)."""
    return json.loads(text, parse_constant=_reject)


def run(capsys, *argv):
    code = main(["fit", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def run_json(capsys, *argv) -> dict:
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    assert err == ""
    assert len(out.strip().splitlines()) == 1  # one object on one line
    data = strict_json(out)
    assert isinstance(data, dict) and KEYS <= data.keys()
    return data


def test_fit_json_reproduces_eq22(capsys):
    data = run_json(capsys, "--points", "4096")
    assert np.round(np.array(data["coefficients"])[:, 0], 3).tolist() == EQ22
    assert data["rule"] == "duffy"
    assert 0 < data["relative_error"] < 1 and data["seconds"] > 0


@pytest.mark.regression
def test_fit_json_points_of_the_duffy_rule(capsys):
    """Snapshot, not an independent check: --points 4096 gives today's Duffy rule of 2 k^3
    nodes with k = 13 (the rounding of ``_refinements``)."""
    assert run_json(capsys, "--points", "4096")["points"] == 2 * 13**3


def test_fit_points_without_a_coarser_rule_are_refused(capsys):
    # 8 points = 2 per axis: the coarser rule (1 per axis) cannot determine c, so there would be
    # no quadrature-error estimate; the fit says the least number of points that has one
    assert main(["fit", "--points", "8", "--json"]) == 2
    assert "ask for at least" in capsys.readouterr().err


def test_fit_json_is_strict_json():
    """A non-finite figure of a report comes out as null, not as the non-JSON Infinity."""
    from ikgym.benchmarks.cli import _json_safe

    assert _json_safe({"error": math.inf, "c": [[1.0, -math.inf]]}) == {"error": None,
                                                                        "c": [[1.0, None]]}


def test_fit_puma560_with_points(capsys):
    data = run_json(capsys, "--robot", "puma560", "--points", "4096")
    c = np.array(data["coefficients"])[:, 0]
    assert len(c) == 4 and abs(c[3]) < 1e-12
    assert data["rule"] == "sobol"  # the default rule is "auto", as in fit()
    np.testing.assert_allclose(c, EQ24, atol=1e-3)


def test_fit_explicit_rule_is_honoured(capsys):
    assert run_json(capsys, "--robot", "puma560", "--points", "256", "--rule", "gauss")[
        "rule"] == "gauss"
    assert run_json(capsys, "--points", "256", "--rule", "sobol")["rule"] == "sobol"


def test_fit_planar_four_links_gives_a_list_of_lists(capsys):
    data = run_json(capsys, "--robot", "planar", "--lengths", "1,1,1,1", "--points", "256")
    c = data["coefficients"]
    assert len(c) == 4 and all(isinstance(row, list) and len(row) == 2 for row in c)


def test_fit_options_reach_the_fit(capsys):
    data = run_json(capsys, "--basis", "polynomial", "--degree", "2", "--points", "216",
                    "--rule", "gauss",
                    "--region", "0:pi/4,0:pi/4,0:pi/4", "--lengths", "1,0.8,0.6",
                    "--masses", "2,1,1")
    assert np.shape(data["coefficients"]) == (9, 1)
    assert data["basis"] == {"name": "polynomial", "n": 3, "degree": 2}
    assert data["points"] == 216


def test_fit_save_writes_a_loadable_map(capsys, tmp_path):
    path = tmp_path / "h.json"
    data = run_json(capsys, "--points", "512", "--out", str(tmp_path), "--save", "h.json")
    amap = AugmentingMap.load(path)
    assert amap.basis == Linear(3) and amap.coefficients.shape == (3, 1)
    np.testing.assert_allclose(amap.coefficients, data["coefficients"])


def test_fit_human_readable_output(capsys, tmp_path):
    path = tmp_path / "h.json"
    code, out, err = run(capsys, "--points", "512", "--out", str(tmp_path), "--save", "h.json")
    assert code == 0 and err == ""
    assert "Ritz fit" in out and "h1(q) =" in out and "E(c*)" in out and "duffy rule" in out
    assert f"saved to '{path}'" in out
    with pytest.raises(ValueError):
        json.loads(out)
    assert AugmentingMap.load(path).s == 1


@pytest.mark.parametrize("argv,message", [
    (["--robot", "kuka"], "unknown robot 'kuka'"),
    (["--basis", "spline"], "unknown basis 'spline'"),
    (["--region", "1:0,0:1,0:1"], "inverted on joint 1"),
    (["--region", "0:1,0:1"], "region has 2 joints"),
    (["--region", "zero:one"], "lo:hi per joint"),
    (["--robot", "planar"], "--robot planar needs --lengths"),
    (["--robot", "planar", "--lengths", "1,x,1"], "--lengths must be comma-separated numbers"),
    (["--lengths", "1,1,abc"], "--lengths must be comma-separated numbers"),
    (["--masses", "1,,1"], "--masses must be comma-separated numbers"),
    (["--lengths", "1,1,1,1"], "masses must be 4 values"),
    (["--lengths", "1,1,1,1", "--masses", "1,1,1,1"], "planar3r has 3 links"),
    (["--robot", "puma560", "--lengths", "1,1,1"], "apply to planar robots"),
    (["--lengths", "1,-1,1"], "lengths"),
    (["--basis", "polynomial", "--degree", "0"], "degree must be an integer >= 1"),
    (["--basis", "polynomial", "--degree", "3", "--points", "8"], "too few quadrature points"),
    (["--points", "0"], "points must be a positive integer"),
    (["--rule", "simpson"], "unknown quadrature rule 'simpson'"),
    (["--tol", "0"], "tol must be positive"),
    (["--basis", "fourier", "--region", "0:0.001,0:0.001,0:0.001", "--points", "512"],
     "ill-conditioned"),
])
def test_bad_input_exits_2_with_a_message(capsys, argv, message):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    assert err.startswith("ikgym fit: error: ") and message in err
    assert "Traceback" not in err


def test_save_outside_the_output_folder_exits_2(capsys, tmp_path):
    code, out, err = run(capsys, "--points", "64", "--out", str(tmp_path), "--save", "../h.json")
    assert code == 2 and "leaves the output folder" in err and "Traceback" not in err
    assert not (tmp_path.parent / "h.json").exists()


@pytest.mark.parametrize("argv", [["fit", "--points", "many"], ["fit", "--frobnicate"], []])
def test_argparse_errors_exit_2(capsys, argv):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err  # one line in the CLI's error style (no usage block)
    assert len(err.strip().splitlines()) == 1 and "error:" in err and "--help" in err


def test_console_script_prints_one_json_object():
    script = Path(sys.executable).with_name("ikgym")
    if not script.exists():
        pytest.skip("the ikgym console script is not installed next to this interpreter")
    proc = subprocess.run([str(script), "fit", "--json", "--points", "512"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    data = strict_json(proc.stdout)
    assert KEYS <= data.keys() and np.shape(data["coefficients"]) == (3, 1)


def test_module_entry_point_reports_bad_input_without_traceback():
    proc = subprocess.run([sys.executable, "-m", "ikgym.benchmarks.cli", "fit", "--robot", "kuka"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert "unknown robot 'kuka'" in proc.stderr and "Traceback" not in proc.stderr


def test_fit_puma560_default_settings_converge_silently(capsys):
    """The paper's PUMA case with the defaults: Sobol's default tol (1e-5) is reached."""
    code, out, err = run(capsys, "--robot", "puma560", "--json")
    assert code == 0 and err == ""
    data = strict_json(out)
    assert data["converged"] and data["rule"] == "sobol" and data["quadrature_error"] < 1e-5
    np.testing.assert_allclose(np.array(data["coefficients"])[:, 0], EQ24, atol=2e-4)


def test_fit_not_converged_says_so_in_one_line(capsys):
    code, out, err = run(capsys, "--rule", "sobol", "--tol", "1e-9", "--json")
    assert code == 0 and strict_json(out)["converged"] is False
    assert err.count("\n") == 1 and err.startswith("ikgym fit: warning: not converged")
    assert "--tol" in err and "Warning" not in err
