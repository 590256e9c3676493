"""Packaging basics: the version in three places, the help texts, the license and citation files."""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from importlib.metadata import metadata, version
from pathlib import Path

import pytest

from ikgym.benchmarks import __version__
from ikgym.benchmarks.cli import parser

ROOT = Path(__file__).resolve().parents[1]


def _subparsers(p: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


def test_version_from_metadata_everywhere(tmp_path):
    assert __version__ == version("ikgym")
    for cmd in (["ikgym", "--version"], [sys.executable, "-m", "ikgym", "--version"]):
        out = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=tmp_path)
        assert out.stdout.strip() == f"ikgym {version('ikgym')}"


def test_top_level_help_names_every_command_without_markup():
    text = parser().format_help()
    commands = _subparsers(parser())
    assert set(commands) == {"fit", "bench", "compare", "train", "train-paths", "heldout",
                             "tune", "compile", "report"}
    for name in commands:
        assert f"    {name}" in text
    assert "``" not in text and ":class:" not in text


@pytest.mark.parametrize("command", sorted(_subparsers(parser())))
def test_every_command_and_option_has_help(command):
    sub = _subparsers(parser())[command]
    missing = [a.option_strings[0] for a in sub._actions
               if a.option_strings and a.help in (None, "")]
    assert not missing, f"ikgym {command}: options without help: {missing}"
    assert sub.description, f"ikgym {command} --help has no description"
    assert "``" not in sub.format_help()


def test_license_is_spdx_and_shipped():
    meta = metadata("ikgym")
    assert meta["License-Expression"] == "MIT"
    assert "MIT License" in (ROOT / "LICENSE").read_text()


def test_citation_names_the_paper_and_the_software():
    yaml = pytest.importorskip("yaml")
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["type"] == "software" and cff["version"] == version("ikgym")
    (paper,) = cff["references"]
    assert paper["title"].startswith("Design of inverse kinematics algorithms: extended Jacobian")


def _name(requirement: str) -> str:
    """The canonical distribution name of a requirement string (PEP 503)."""
    return re.sub(r"[-_.]+", "-", re.split(r"[\s<>=!~;\[(]", requirement, maxsplit=1)[0]).lower()


def _locked() -> dict[str, str]:
    lines = (ROOT / "constraints" / "ci.txt").read_text().splitlines()
    pins = dict(line.split("==") for line in lines if line and not line.startswith("#"))
    return {_name(k): v for k, v in pins.items()}


def test_the_lock_pins_every_package_of_every_extra():
    """constraints/ci.txt holds an exact version of every dependency and of every extra's
    package (a package missing from it would be installed at whatever version the index has)."""
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    wanted = {_name(r) for r in project["dependencies"]}
    wanted |= {_name(r) for extra in project["optional-dependencies"].values() for r in extra}
    locked = _locked()
    assert wanted - set(locked) == set()
    assert all(re.fullmatch(r"[0-9][0-9A-Za-z.]*", v) for v in locked.values()), locked
    assert locked["torch"] == "2.13.0"  # the CPU build on disk, not an index's CUDA build


def test_the_contributor_set_up_installs_with_the_lock():
    """Every pip line of .ci/run's contributor set-up names the lock; the user's light install
    (the first venv) stays loose."""
    run = (ROOT / ".ci" / "run").read_text()
    light, contributor = run.split("# --- README: contributor set-up ---")
    installs = [line for line in contributor.splitlines() if line.startswith("pip install")]
    assert installs and all("-c constraints/ci.txt" in line for line in installs)
    assert "constraints" not in light


def test_every_command_with_workers_takes_force_workers():
    """The cores check names --force-workers, so every command it guards has the flag."""
    for name, sub in _subparsers(parser()).items():
        flags = {f for a in sub._actions for f in a.option_strings}
        if "--workers" in flags:
            assert "--force-workers" in flags, f"ikgym {name} has --workers, no --force-workers"


def test_the_missing_extra_hint_matches_the_install(tmp_path):
    from ikgym.robots.extras import install_hint

    here = install_hint("rl")
    assert "pip install -e '.[rl]'" in here and "checkout" in here  # this test runs in one
    assert install_hint("rl", root=tmp_path) == "pip install 'ikgym[rl]'"  # a wheel install
