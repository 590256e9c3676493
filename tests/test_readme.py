"""The README's code blocks run: Python blocks as scripts, command blocks in a shell, and the
set-up blocks are the lines ``.ci/run`` runs (verbatim, in a fresh virtual environment)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
BLOCKS = re.findall(r"^```(\w+)\n(.*?)^```", README, re.MULTILINE | re.DOTALL)
#: most lines the README may have: the manual is the docs site
MAX_LINES = 250


def is_setup(block: str) -> bool:
    return any(line.startswith(("python3 -m venv", "pip install")) for line in block.splitlines())


def _ids(blocks):
    return [f"{lang}-{i}" for i, (lang, _) in enumerate(blocks)]


PYTHON = [(lang, b) for lang, b in BLOCKS if lang == "python"]
COMMANDS = [(lang, b) for lang, b in BLOCKS if lang == "bash" and not is_setup(b)]
SETUP = [(lang, b) for lang, b in BLOCKS if lang == "bash" and is_setup(b)]


def test_readme_is_a_front_door():
    assert len(README.splitlines()) <= MAX_LINES
    assert PYTHON and COMMANDS and SETUP
    assert not re.search(r"\bsessions?\b", README, re.IGNORECASE)
    assert "Design of inverse kinematics algorithms" in README  # the paper, by title


@pytest.mark.parametrize("block", [b for _, b in SETUP], ids=_ids(SETUP))
def test_setup_blocks_are_what_ci_runs(block):
    ci = {line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()}
    absent = [line for line in block.splitlines() if line.strip() and line.strip() not in ci]
    assert not absent, f".ci/run does not run these README lines: {absent}"


def _run(cmd, tmp_path):
    env = {**os.environ, "MPLBACKEND": "Agg",
           "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    run = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, f"{cmd} failed:\n{run.stdout}\n{run.stderr}"
    return run


@pytest.mark.parametrize("block", [b for _, b in PYTHON], ids=_ids(PYTHON))
def test_python_block_runs(block, tmp_path):
    _run([sys.executable, "-c", block], tmp_path)


@pytest.mark.parametrize("block", [b for _, b in COMMANDS], ids=_ids(COMMANDS))
def test_command_block_runs(block, tmp_path):
    _run(["bash", "-euo", "pipefail", "-c", block], tmp_path)
