"""Methods on the leaderboard: a method is a policy on an environment (adding one adds a row)."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..envs import ZeroPolicy
from ..fitting import AugmentingMap, fit
from ..robots import Manipulator


@dataclass(frozen=True)
class Method:
    """``inverse`` for the env, the Ritz basis of an EJ method, and a policy maker."""

    name: str
    inverse: str
    basis: str | None = None  #: Ritz basis for "ej" methods
    degree: int = 1
    description: str = ""
    mode: str = "-"  #: residual mode (agents: "episode" or "step"; baselines: "-")
    env_kwargs: dict = field(default_factory=dict)
    robot: str | None = None  #: the one robot the method is for (an agent's), or None: every

    def make_policy(self, env):
        """The zero action: the plain inverse, or for EJ methods the Ritz baseline itself."""
        return ZeroPolicy(env.action_space, self.name)

    def ritz_map(self, robot: Manipulator, tol: float) -> AugmentingMap | None:
        if self.inverse != "ej":
            return None
        return fit(robot, self.basis, degree=self.degree, tol=tol).map


BASELINES = {
    m.name: m
    for m in (
        Method("pinv", "pinv", description="Moore-Penrose pseudo-inverse"),
        Method("dc", "dc", description="dynamically consistent inverse (Khatib)"),
        Method("dls", "dls", description="damped least squares, lambda = 0.05"),
        Method("ej-ritz", "ej", "linear", description="extended Jacobian, Ritz fit, linear basis "
                                                       "(the paper's)"),
        Method("ej-ritz-poly2", "ej", "polynomial", 2,
               description="extended Jacobian, Ritz fit, polynomial degree 2"),
        Method("ej-ritz-fourier1", "ej", "fourier", 1,
               description="extended Jacobian, Ritz fit, linear + Fourier order 1"),
    )
}


def methods(names=None, agents_dir=None) -> list[Method]:
    """The requested methods by name (default: every baseline, and every agent found).

    ``agents_dir``: a folder of agents written by ``ikgym train`` (see
    :mod:`ikgym.benchmarks.agents`); each complete agent in it becomes one more method, named
    ``<algo>-<mode>-<task>-s<seed>``, for the one robot it was trained on (agents of the same
    name for two robots are two methods, each scored on its own robot).
    """
    available = list(BASELINES.values())
    if agents_dir is not None:
        from .agents import discover  # agents.py builds on Method

        available += discover(agents_dir)
    if names is None:
        return available
    known = {m.name for m in available}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"unknown method(s) {', '.join(unknown)}; choose from "
                         f"{', '.join(dict.fromkeys(m.name for m in available))}")
    return [m for n in dict.fromkeys(names) for m in available if m.name == n]
