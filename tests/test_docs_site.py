"""The documentation site's sources: an image per registered env, relative links that resolve,
the drafts kept out of the build. (The build itself, ``sphinx-build -W``, runs in .ci/run.)"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest

import ikgym.envs  # noqa: F401  (registers the ids)

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS / "_ext"))
import env_pages  # noqa: E402  (the docs' own extension, importable without Sphinx)

IDS = [i for i in gym.registry if i.startswith("ikgym/")]


@pytest.mark.parametrize("env_id", IDS)
def test_every_env_has_a_rendered_image(env_id):
    assert (DOCS / "_static" / "envs" / f"{env_id.split('/', 1)[1]}.png").stat().st_size > 0
    from PIL import Image

    with Image.open(DOCS / "_static" / "envs" / f"{env_id.split('/', 1)[1]}.gif") as gif:
        assert gif.n_frames > 5  # an animation of the episode


@pytest.mark.parametrize("env_id", IDS)
def test_env_page_snippet_runs_and_its_defaults_are_the_envs(env_id, tmp_path):
    if "Panda" in env_id:
        pytest.importorskip("pinocchio", reason="the robots extra")
    spec = gym.spec(env_id)
    page = env_pages.page(spec)
    assert "## Usage" in page and "## Actions by inverse" in page
    block = re.search(r"^```python\n(.*?)^```", page, re.MULTILINE | re.DOTALL)[1]
    run = subprocess.run([sys.executable, "-c", block], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    core = gym.make(env_id, kernel="numpy").unwrapped.core
    checked = 0
    for name, default in env_pages.arguments(spec):
        for owner in (core, core.scenario, core.integrator, core.reward_weights):
            if name not in ("robot", "inverse", "blend", "kernel") and hasattr(owner, name):
                assert getattr(owner, name) == default, name
                checked += 1
                break
    assert checked >= 12


def test_env_page_is_the_docstring_as_myst():
    page = env_pages.page(gym.spec("ikgym/Planar3R-v0"))
    assert "## Action Space" in page and "## Version History" in page
    assert "``" not in page.replace("```", "") and ".. math::" not in page
    assert "$$\n\\dot q = J^{\\#}(q)" in page


@pytest.mark.parametrize("source", [ROOT / "README.md", *sorted(DOCS.glob("*.md"))],
                         ids=lambda p: p.name)
def test_relative_links_resolve(source):
    links = re.findall(r"\]\(([^)#:\s]+)(?:#[^)]*)?\)", source.read_text())
    generated = {"envs/index.md", "docs/envs/index.md"}  # written at build time
    broken = [link for link in links if link not in generated
              and not (source.parent / link).exists()]
    assert not broken, f"{source.name}: links to missing files {broken}"


def test_drafts_stay_out_of_the_build():
    conf = (DOCS / "conf.py").read_text()
    assert re.search(r"exclude_patterns = \[[^\]]*\"drafts\"", conf)


DOC_BLOCKS = [(page.name, i, block) for page in sorted(DOCS.glob("*.md"))
              for i, block in enumerate(re.findall(r"^```python\n(.*?)^```", page.read_text(),
                                                   re.MULTILINE | re.DOTALL))]


@pytest.mark.parametrize("page, index, block", DOC_BLOCKS,
                         ids=[f"{p}-{i}" for p, i, _ in DOC_BLOCKS])
def test_python_blocks_of_the_pages_run(page, index, block, tmp_path):
    if "UrdfArm" in block or "MjcfArm" in block:
        pytest.importorskip("pinocchio", reason="the robots extra")
    run = subprocess.run([sys.executable, "-c", block], cwd=tmp_path, capture_output=True,
                         text=True, timeout=900, env={**os.environ, "MPLBACKEND": "Agg"})
    assert run.returncode == 0, f"{page} block {index}:\n{run.stderr}"
