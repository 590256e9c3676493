"""Rows of the leaderboard: a built-in inverse as a policy on an environment (:class:`Method`), or
a protocol method (:class:`ProtocolRow`: an object with ``velocity(q, y_d, yd_dot)``, made where
its unit runs). Adding one adds a row."""

from __future__ import annotations

import importlib
import os
import sys
from dataclasses import dataclass, field

import numpy as np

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
    spec: str = ""  #: an outside row's "module:attribute" ("" for the built-in rows)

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

    scenarios: tuple | None = None  #: the scenarios it runs (None: each it applies to)

    def make(self, ritz_map=None):
        """The method object of ``spec``."""
        return load_spec(self.spec)


@dataclass(frozen=True)
class PolicyRow(Method):
    """A residual policy for the envs as a row: ``spec`` names an object with ``inverse`` (the
    env's inverse it steers: "ej" runs on the Ritz fit, "pinv", "dc", "dls", "blend") and
    ``predict(observation)`` (a stable-baselines3 model's: (action, state), or the action
    alone), or a callable observation -> action. It runs in the scenario's env (the compiled
    kernel), as an agent does; the zero action is the plain inverse."""

    def make_policy(self, env):
        return OutsidePolicy(load_spec(self.spec), env.action_space)


class OutsidePolicy:
    """``predict(obs, deterministic=True) -> (action, None)`` of an outside policy."""

    def __init__(self, policy, action_space):
        self.policy, self.shape = policy, action_space.shape

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        predict = getattr(self.policy, "predict", None)
        out = (predict(observation, deterministic=deterministic) if predict
               else self.policy(observation))
        action = out[0] if isinstance(out, tuple) else out
        try:
            action = np.asarray(action, dtype=float).reshape(self.shape)
        except (TypeError, ValueError):
            raise ValueError(f"the policy returned {type(action).__name__} "
                             f"{str(action)[:60]!r}, not {self.shape} numbers") from None
        return action, state


def is_policy(obj) -> bool:
    """Whether an outside object is a residual policy (``inverse`` and ``predict`` or a call)
    rather than a velocity-level method."""
    return (not callable(getattr(obj, "velocity", None)) and isinstance(getattr(obj, "inverse",
                                                                                 None), str)
            and (callable(getattr(obj, "predict", None)) or callable(obj)))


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
    if isinstance(obj, type) or callable(obj) and not callable(getattr(obj, "velocity", None)) \
            and not is_policy(obj):
        try:
            obj = obj()
        except Exception as err:
            raise ValueError(f"--method {spec!r}: calling {attr}() raised "
                             f"{type(err).__name__}: {err}") from None
    return obj
