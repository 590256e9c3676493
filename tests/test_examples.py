"""Every file in examples/ runs, with a short budget, in a fresh folder.

A file's budget is its first command-line argument (``BUDGETS``); every example also sees
``IKGYM_EXAMPLE_QUICK=1``. An example whose imports, or whose docstring's "Needs the X extra",
name a package that is not installed is skipped with the package's name.
"""

from __future__ import annotations

import ast
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.py"))
#: short budgets (first argument) of the examples that take one
BUDGETS = {"ppo_planar3r.py": ["256"], "vector_env.py": ["16"], "fit_urdf_map.py": ["1024"],
           "render_episode.py": ["5"], "your_method.py": ["--paths", "4"]}
#: the module that stands for each extra
EXTRAS = {"rl": "stable_baselines3", "robots": "pinocchio", "scale": "ray"}


def missing(path: Path) -> list[str]:
    """Top-level modules the example needs that are not installed."""
    tree = ast.parse(path.read_text())
    names = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
             for a in n.names}
    names |= {n.module.split(".")[0] for n in ast.walk(tree)
              if isinstance(n, ast.ImportFrom) and n.module and n.level == 0}
    names |= {EXTRAS[e] for e in re.findall(r"[Nn]eeds the (\w+) extra",
                                            ast.get_docstring(tree) or "") if e in EXTRAS}
    return sorted(n for n in names if importlib.util.find_spec(n) is None)


def test_there_are_examples():
    assert {p.name for p in EXAMPLES} >= set(BUDGETS)


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(path, tmp_path):
    absent = missing(path)
    if absent:
        pytest.skip(f"{path.name} needs {', '.join(absent)}")
    env = {**os.environ, "IKGYM_EXAMPLE_QUICK": "1", "MPLBACKEND": "Agg"}
    run = subprocess.run([sys.executable, str(path), *BUDGETS.get(path.name, [])],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, f"{path.name} failed:\n{run.stdout}\n{run.stderr}"
    assert run.stdout.strip(), f"{path.name} printed nothing"
