"""The built site works offline: every script, stylesheet and font it loads is its own (MathJax is
bundled, sphinx-mathjax-offline), and options print with two hyphens (no smart dashes)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx")
pytest.importorskip("furo")
pytest.importorskip("myst_parser")

DOCS = Path(__file__).resolve().parents[1] / "docs"
#: what a page loads: script src, link href (stylesheets, fonts, preloads), CSS url()
LOADS = re.compile(r"""<script[^>]*\bsrc="([^"]+)"|<link[^>]*\bhref="([^"]+)"|"""
                   r"""url\(["']?([^"')]+)""")


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("html")
    run = subprocess.run([sys.executable, "-m", "sphinx", "-q", "-b", "html", str(DOCS), str(out)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    return out


def test_nothing_is_loaded_from_the_network(site):
    remote = {}
    for page in list(site.rglob("*.html")) + list((site / "_static").glob("*.css")):
        for match in LOADS.finditer(page.read_text(errors="replace")):
            target = next(g for g in match.groups() if g)
            if re.match(r"(https?:)?//", target):
                remote.setdefault(target, page.name)
    assert not remote, f"loaded from the network: {remote}"


def test_math_pages_load_the_bundled_mathjax(site):
    pages = [p for p in site.rglob("*.html") if 'class="math' in p.read_text()]
    assert pages, "no page shows math"
    for page in pages:
        src = re.search(r'src="([^"]*mathjax/tex-chtml\.js)"', page.read_text())
        assert src, page
        assert (page.parent / src.group(1)).resolve().is_file()
    assert (site / "_static" / "mathjax" / "output" / "chtml" / "fonts" / "woff-v2").is_dir()


def test_options_print_with_two_hyphens(site):
    cli = (site / "cli.html").read_text()
    assert "--tol" in cli and "--workers" in cli
    assert "\u2013tol" not in cli and "\u2013workers" not in cli
