"""Optional dependencies (extras): a missing one is a one-line message that names it."""

from __future__ import annotations

import importlib
from pathlib import Path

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
                f"installed ({name}: {err.msg}); {install_hint(extra)}") from None
    return loaded[0] if loaded else None


def install_hint(extra: str, root: Path | None = None) -> str:
    """How to add ``extra`` here: ``pip install -e '.[extra]'`` in a checkout (the source tree
    ``root`` beside a pyproject.toml, by default this file's), ``pip install 'ikgym[extra]'``
    for an installed ikgym."""
    root = Path(__file__).resolve().parents[1] if root is None else Path(root)
    if (root / "pyproject.toml").is_file() and (root / "robots").is_dir():
        return f"in the checkout {str(root)!r}: pip install -e '.[{extra}]'"
    return f"pip install 'ikgym[{extra}]'"
