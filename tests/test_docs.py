"""The runnable examples in the docstrings (doctests), run from the installed package.

Every public function of ``ikgym.robots`` and ``ikgym.inverses`` (null_space.py aside) and
``ikgym.fitting``'s ``fit`` and ``AugmentingMap`` carries an example; these tests run them and
check that none is missing.
"""

from __future__ import annotations

import doctest
import importlib
import inspect
import pkgutil

import pytest

import ikgym.fitting
import ikgym.inverses
import ikgym.robots

FLAGS = doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS


def modules(package):
    return [f"{package.__name__}.{m.name}" for m in pkgutil.iter_modules(package.__path__)]


#: modules whose examples build URDF arms (the robots extra)
NEEDS_PINOCCHIO = {"ikgym.robots.urdf", "ikgym.robots.presets", "ikgym.robots.mjcf"}
MODULES = modules(ikgym.robots) + modules(ikgym.inverses) + modules(ikgym.fitting)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    if name in NEEDS_PINOCCHIO:
        pytest.importorskip("pinocchio", reason="the robots extra is not installed")
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=FLAGS, verbose=False, report=True)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"


def _documented(obj) -> bool:
    return ">>>" in (inspect.getdoc(obj) or "")


def public_callables():
    null_space = {"dynamically_consistent_frame", "null_space_basis"}  # documented elsewhere
    for package in (ikgym.robots, ikgym.inverses):
        for name in package.__all__:
            obj = getattr(package, name)
            if name in null_space or not callable(obj) or (
                    inspect.isclass(obj) and issubclass(obj, BaseException)):
                continue
            yield f"{package.__name__}.{name}", obj
            if inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    if not attr.startswith("_") and inspect.isfunction(member):
                        yield f"{package.__name__}.{name}.{attr}", member
    yield "ikgym.fitting.fit", ikgym.fitting.fit
    yield "ikgym.fitting.AugmentingMap", ikgym.fitting.AugmentingMap


PUBLIC = dict(public_callables())


@pytest.mark.parametrize("name", list(PUBLIC))
def test_public_callables_have_an_example(name):
    assert _documented(PUBLIC[name]), f"{name} has no example in its docstring"
