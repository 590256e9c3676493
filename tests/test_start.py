"""Cheap commands stay cheap: the parser and ``ikgym fit`` load no heavy module, and a Ctrl-C
while the command line is still loading is one line and exit code 130."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from ikgym.benchmarks import cli

#: modules no command's parser may load (each costs 0.1-1 s to import)
HEAVY = ("gymnasium", "ikgym.envs", "scipy.stats", "numba", "torch", "matplotlib",
         "stable_baselines3", "ray", "mujoco", "pinocchio")


def _loaded(code: str, cwd: Path) -> list[str]:
    """The HEAVY modules loaded by ``code`` in a fresh interpreter."""
    probe = (f"{code}\nimport json, sys\n"
             f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True,
                         cwd=cwd)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_building_every_parser_loads_no_heavy_module(tmp_path):
    assert _loaded("from ikgym.benchmarks.cli import parser; parser()", tmp_path) == []


def test_the_readme_snippet_loads_neither_numba_nor_scipy_stats_in_its_first_episode(tmp_path):
    code = ("import gymnasium as gym, ikgym.envs\n"
            "env = gym.make('ikgym/Planar3R-v0', inverse='ej', task='cycle')\n"
            "obs, info = env.reset(seed=0)\n"
            "env.step(env.action_space.sample())\n"
            "assert info['engine'] == 'numpy'")
    loaded = _loaded(code, tmp_path)
    assert loaded == ["gymnasium", "ikgym.envs"], loaded


def test_importing_the_envs_loads_no_numba_scipy_or_plotting(tmp_path):
    probe = ("import sys, ikgym.envs\n"
             "print([m for m in sys.modules if m.split('.')[0] in ('numba', 'scipy', 'matplotlib',"
             " 'torch', 'pymunk', 'tqdm')])")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True, cwd=tmp_path)
    assert out.stdout.strip() == "[]", out.stdout


def test_ikgym_fit_loads_neither_gymnasium_nor_the_envs(tmp_path):
    code = ("from ikgym.benchmarks.cli import main\n"
            "assert main(['fit', '--robot', 'puma560', '--points', '256', '--quiet']) == 0")
    loaded = _loaded(code, tmp_path)
    assert loaded == ["scipy.stats"], loaded  # its Sobol rule; the fit needs no numba


def test_ctrl_c_while_the_command_line_loads_is_one_line(tmp_path):
    """A KeyboardInterrupt raised by the import of the CLI module (as a Ctrl-C in the first
    fraction of a second does) gives one line and 130, not the import's traceback."""
    code = ("import sys\n"
            "class Interrupting:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name == 'ikgym.benchmarks.cli':\n"
            "            raise KeyboardInterrupt\n"
            "sys.meta_path.insert(0, Interrupting())\n"
            "from ikgym.__main__ import run\n"
            "sys.exit(run())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path)
    assert out.returncode == 130, out.stderr
    assert out.stderr.strip().splitlines() == ["ikgym: interrupted while starting; nothing was run"]


def test_ctrl_c_while_the_parser_is_built_is_one_line(monkeypatch, capsys):
    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "parser", interrupted)
    assert cli.main(["--version"]) == 130
    assert capsys.readouterr().err.strip().splitlines() == [
        "ikgym: interrupted while starting; nothing was run"]
