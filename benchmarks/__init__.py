"""ikgym.benchmarks: the bench, the learning benchmark and the ``ikgym`` command line.

``__version__`` is the installed distribution's version (``importlib.metadata``; one source,
pyproject.toml). It lives here because ``ikgym`` itself is a namespace package (no
``ikgym/__init__.py``) and so carries no attributes of its own.
"""

from importlib.metadata import version

__version__ = version("ikgym")
