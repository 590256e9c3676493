"""Rows of the leaderboard: a built-in inverse as a policy on an environment (:class:`Method`), or
a protocol method (:class:`ProtocolRow`: an object with ``velocity(q, y_d, yd_dot)``, made where
its unit runs). Adding one adds a row."""

from __future__ import annotations

import importlib
import os
import sys
from dataclasses import dataclass, field

from ..envs import ZeroPolicy
from ..envs.scenarios_panda import fit_region
from ..fitting import AugmentingMap, fit
from ..robots import Manipulator


@dataclass(frozen=True)
class Method:
    """``inverse`` for the env, the Ritz basis of an EJ method, and a policy maker."""

    name: str
    inverse: str
    basis: str | None = None  #: Ritz basis for "ej" methods
    degree: int = 1
    mode: str = "-"  #: residual mode (agents: "episode" or "step"; baselines: "-")
    env_kwargs: dict = field(default_factory=dict)
    robot: str | None = None  #: the one robot the method is for (an agent's), or None: every
    group: str = ""  #: rows of one group are aggregated over seeds (agents); "" for baselines
    seed: int | None = None  #: the training seed of an agent
    weight: str = "inertia"  #: the inverse the Ritz fit approximates: DC ("inertia") or pinv

    def make_policy(self, env):
        """The zero action: the plain inverse, or for EJ methods the Ritz baseline itself."""
        return ZeroPolicy(env.action_space, self.name)

    def ritz_map(self, robot: Manipulator, tol: float) -> AugmentingMap | None:
        if self.inverse != "ej" or self.basis is None:
            return None
        return fit(robot, self.basis, fit_region(robot), degree=self.degree, tol=tol,
                   weight=self.weight).map


BASELINES = {
    m.name: m
    for m in (
        Method("pinv", "pinv"),
        Method("dc", "dc"),
        Method("dls", "dls"),
        Method("ej-ritz", "ej", "linear"),
        Method("ej-ritz-poly2", "ej", "polynomial", 2),
        Method("ej-ritz-fourier1", "ej", "fourier", 1),
        Method("ej-ritz-pinv", "ej", "linear", weight="identity"),
    )
}


@dataclass(frozen=True)
class ProtocolRow(Method):
    """A protocol method (:class:`ikgym.benchmarks.IKMethod`) as a row: ``spec`` names it
    ("module:attribute", a method object, a class or a factory called with no arguments), and
    each unit makes its own with :meth:`make` (in the worker that runs it)."""

    spec: str = ""
    scenarios: tuple | None = None  #: the scenarios it runs (None: each it applies to)

    def make(self, ritz_map=None):
        """The method object of ``spec``."""
        return load_spec(self.spec)


def load_spec(spec: str):
    """The method named by "module:attribute" (the module imported as Python imports it: on
    ``sys.path``); a class or a factory is called with no arguments. ValueError naming what to
    change where the module, the attribute or the call fails."""
    module, sep, attr = spec.partition(":")
    if not sep or not module or not attr or not all(
            part.isidentifier() for part in module.split(".") + attr.split(".")):
        raise ValueError(f"--method {spec!r} must be module:attribute (e.g. "
                         f"mypkg.mymethod:make_method)")
    here = os.getcwd()
    if here not in sys.path and "" not in sys.path:  # the current folder, as python -m has it
        sys.path.append(here)
    try:
        obj = importlib.import_module(module)
    except ImportError as err:
        raise ValueError(f"--method {spec!r}: cannot import {module!r} ({err}); run from the "
                         f"folder that holds it or add it to PYTHONPATH") from None
    except Exception as err:  # the module itself fails (a SyntaxError, an error at import)
        raise ValueError(f"--method {spec!r}: importing {module!r} raised "
                         f"{type(err).__name__}: {err}") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"--method {spec!r}: {module!r} has no attribute {part!r}")
        obj = getattr(obj, part)
    if callable(obj) and not callable(getattr(obj, "velocity", None)) or isinstance(obj, type):
        try:
            obj = obj()
        except Exception as err:
            raise ValueError(f"--method {spec!r}: calling {attr}() raised "
                             f"{type(err).__name__}: {err}") from None
    return obj
