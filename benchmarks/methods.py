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


def methods(names=None) -> list[Method]:
    """The requested methods by name (default: every baseline)."""
    available = dict(BASELINES)
    if names is None:
        return list(available.values())
    unknown = [n for n in names if n not in available]
    if unknown:
        raise ValueError(f"unknown method(s) {', '.join(unknown)}; choose from "
                         f"{', '.join(available)}")
    return [available[n] for n in names]
