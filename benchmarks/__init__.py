"""ikgym.benchmarks: the bench, the method protocol, the learning benchmark and the ``ikgym``
command line.

Score a method of your own: :class:`IKMethod` (the protocol), :func:`evaluate` (a suite, a robot:
:class:`Results`), :func:`compare` (beside the published rows), :data:`SUITES`.

``__version__`` is the installed distribution's version (``importlib.metadata``; one source,
pyproject.toml). It lives here because ``ikgym`` itself is a namespace package (no
``ikgym/__init__.py``) and so carries no attributes of its own.
"""

from importlib.metadata import version
from typing import TYPE_CHECKING

from ..robots.lazy import attach

__version__ = version("ikgym")

__getattr__, __dir__ = attach(__name__, {
    "IKMethod": "protocol.method", "MethodInverse": "protocol.method",
    "evaluate": "protocol.results", "Results": "protocol.results",
    "compare": "protocol.compare", "SUITES": "protocol.suites", "get_suite": "protocol.suites"})

if TYPE_CHECKING:
    from .protocol.compare import compare
    from .protocol.method import IKMethod, MethodInverse
    from .protocol.results import Results, evaluate
    from .protocol.suites import SUITES, get_suite

__all__ = ["SUITES", "IKMethod", "MethodInverse", "Results", "__version__", "compare",
           "evaluate", "get_suite"]
