"""Sphinx configuration of the ikgym documentation (furo theme, MyST Markdown).

Build: ``sphinx-build -W -b html docs docs/_build/html`` (the ``docs`` extra). The environment
pages (docs/envs/) are generated at build time from the registry and the env docstrings
(``_ext/env_pages.py``); their images are ``docs/_static/envs/*.png`` (``docs/render_envs.py``).
"""

import sys
from importlib.metadata import version as _version
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

project = "ikgym"
author = "The ikgym contributors"
copyright = "2026, The ikgym contributors"
release = _version("ikgym")

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax 3 bundled into _static: math renders offline
    "sphinx.ext.viewcode",
    "sphinxarg.ext",
    "env_pages",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
# drafts/ holds prose not yet folded into the pages; _build is the output
exclude_patterns = ["_build", "drafts", "README.md"]
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# no "smart" dashes or quotes: options print as --tol, and copy-paste works
smartquotes = False

html_theme = "furo"
html_title = f"ikgym {release}"
html_static_path = ["_static"]

autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_typehints = "description"
