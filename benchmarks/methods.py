"""Methods on the leaderboard: a method is a policy on an environment (adding one adds a row)."""

from __future__ import annotations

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
