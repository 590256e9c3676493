"""Lazy public names for a package (Scientific Python's SPEC 1): a submodule is imported at the
first use of one of its names, so that importing a light corner of ikgym (a command's parser,
``ikgym.robots.validation``) does not load numba or scipy.stats."""

from __future__ import annotations

import importlib
from collections.abc import Callable


def attach(package: str, homes: dict[str, str]) -> tuple[Callable, Callable]:
    """``__getattr__`` and ``__dir__`` for ``package`` whose public name ``k`` lives in its
    submodule ``homes[k]``."""

    def __getattr__(name: str):
        if name not in homes:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{homes[name]}"), name)
        setattr(importlib.import_module(package), name, value)  # found directly from now on
        return value

    def __dir__() -> list[str]:
        return sorted(homes)

    return __getattr__, __dir__
