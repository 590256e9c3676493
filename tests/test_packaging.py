"""Packaging basics: the version in three places, the help texts, the license and citation files."""

from __future__ import annotations

import argparse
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
    assert set(commands) == {"fit", "bench", "train", "train-paths", "heldout", "tune",
                             "compile", "report"}
    for name in commands:
        assert f"    {name}" in text
    assert "``" not in text and ":class:" not in text


@pytest.mark.parametrize("command", ["fit", "bench", "train", "train-paths", "heldout", "tune"])
def test_every_option_has_help(command):
    sub = _subparsers(parser())[command]
    missing = [a.option_strings[0] for a in sub._actions
               if a.option_strings and a.help in (None, "")]
    assert not missing, f"ikgym {command}: options without help: {missing}"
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
