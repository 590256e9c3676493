"""Optional dependencies (extras): a missing one is a one-line message that names it."""

from __future__ import annotations

import importlib

#: extra -> what it installs (the README's Quick start installs them all)
EXTRAS = {
    "rl": "stable-baselines3 and torch",
    "robots": "pin (Pinocchio), example-robot-data and mujoco",
    "scale": "ray and optuna",
    "peers": "mink, pin-pink, qpsolvers and daqp",
}


class MissingExtra(ImportError):
    """An optional dependency is not installed; the message says which extra brings it."""


def require_extra(extra: str, *modules: str):
    """Import ``modules`` (returning the first), or raise :class:`MissingExtra` naming ``extra``.

    >>> require_extra("rl", "json").__name__
    'json'
    >>> require_extra("rl", "no_such_module")
    Traceback (most recent call last):
    ...
    ikgym.robots.extras.MissingExtra: this needs the rl extra (stable-baselines3 and torch), ...
    """
    loaded = []
    for name in modules:
        try:
            loaded.append(importlib.import_module(name))
        except ImportError as err:
            raise MissingExtra(
                f"this needs the {extra} extra ({EXTRAS.get(extra, extra)}), which is not "
                f"installed ({name}: {err.msg}); in a checkout: "
                f"pip install -e '.[{extra}]'") from None
    return loaded[0] if loaded else None
