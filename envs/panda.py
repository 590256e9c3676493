"""The ``ikgym/Panda-v0`` and ``ikgym/Panda-Dynamics-v0`` makers (scenario data in
:mod:`ikgym.envs.scenarios_panda`). Constructing the envs needs the ``robots`` extra."""

from __future__ import annotations

from functools import lru_cache

from .scenarios_panda import FIT_POINTS, HOLD_GAIN, fit_region


@lru_cache(maxsize=16)
def ritz_map(robot_task: str = "pose", basis: str = "linear", degree: int = 1,
             weight: str = "inertia"):
    """The Ritz map of the Panda envs (fitted once per process and kept: maps are immutable)."""
    from ..fitting import fit
    from ..robots import panda

    robot = panda(robot_task)
    return fit(robot, basis, fit_region(robot), degree=degree, points=FIT_POINTS,
               weight=weight).map


def _panda_env(cls, robot_task, inverse, task, ritz_map_, basis, degree, kwargs):
    from ..fitting.bases import BASES
    from ..robots import panda
    from ..robots.urdf import TASKS
    from ..robots.validation import choice, positive_int

    if "robot" in kwargs:  # else a TypeError (multiple values), which gym.make echoes whole
        raise ValueError("the Panda's ids make the Panda (robot_task='pose' or 'position'); "
                         "make another robot's own id (ikgym.envs.ENV_IDS) instead of robot=")
    # the map's cache is keyed by them: names and an integer, not a TypeError from the lookup
    choice(robot_task, "robot_task", TASKS)
    choice(basis, "basis", BASES)
    positive_int(degree, "degree")

    blend = kwargs.get("blend", ())  # checked by make_inverse
    uses_ej = inverse == "ej" or (inverse == "blend" and isinstance(blend, (tuple, list))
                                  and "ej" in blend)
    if uses_ej and ritz_map_ is None:  # the ej, or the blend's ej part, on the Panda's map
        ritz_map_ = ritz_map(robot_task, basis, degree)
    return cls(panda(robot_task), inverse, task, ritz_map=ritz_map_, basis=basis,
               degree=degree, **kwargs)


def make_kinematic(inverse: str = "ej", task: str = "reach", *, robot_task: str = "pose",
                   ritz_map=None, basis: str = "linear", degree: int = 1, **kwargs):
    """``ikgym/Panda-v0``: :class:`~ikgym.envs.kinematic.KinematicEnv` on the Panda."""
    from .kinematic import KinematicEnv

    return _panda_env(KinematicEnv, robot_task, inverse, task, ritz_map, basis, degree, kwargs)


def make_dynamic(inverse: str = "ej", task: str = "hold", *, robot_task: str = "pose",
                 ritz_map=None, basis: str = "linear", degree: int = 1,
                 gamma0_gain: float = HOLD_GAIN, backend: str = "analytic", **kwargs):
    """``ikgym/Panda-Dynamics-v0``: :class:`~ikgym.envs.dynamic.DynamicEnv` (torque control
    through Pinocchio's dynamics) on the Panda, Gamma_0 toward :data:`HOLD_Q_REF`;
    ``backend="mujoco"``: MuJoCo integrates the motion (:mod:`ikgym.envs.mujoco_arm`)."""
    from .dynamic import DynamicEnv

    kwargs["gamma0_gain"], kwargs["backend"] = gamma0_gain, backend
    return _panda_env(DynamicEnv, robot_task, inverse, task, ritz_map, basis, degree, kwargs)


#: env id -> entry point (registered by ``ikgym.envs``, apart from the 3R/PUMA ENV_IDS)
def make_kinematic_vector(num_envs: int = 1, inverse: str = "ej", task: str = "reach", *,
                          robot_task: str = "pose", ritz_map=None, basis: str = "linear",
                          degree: int = 1, **kwargs):
    """The vector form of ``ikgym/Panda-v0``
    (:class:`~ikgym.envs.vector.KinematicVectorEnv`, ``gym.make_vec``)."""
    from .vector import KinematicVectorEnv

    def make(robot, inverse, task, **kw):
        return KinematicVectorEnv(num_envs, robot, inverse, task, **kw)

    return _panda_env(make, robot_task, inverse, task, ritz_map, basis, degree, kwargs)


def make_dynamic_vector(num_envs: int = 1, inverse: str = "ej", task: str = "hold", *,
                        robot_task: str = "pose", ritz_map=None, basis: str = "linear",
                        degree: int = 1, gamma0_gain: float = HOLD_GAIN, **kwargs):
    """The vector form of ``ikgym/Panda-Dynamics-v0`` (analytic backend,
    :class:`~ikgym.envs.vector.DynamicVectorEnv`)."""
    from .vector import DynamicVectorEnv

    def make(robot, inverse, task, **kw):
        return DynamicVectorEnv(num_envs, robot, inverse, task, **kw)

    kwargs["gamma0_gain"] = gamma0_gain
    return _panda_env(make, robot_task, inverse, task, ritz_map, basis, degree, kwargs)


#: the Panda's ids: (entry point, vector entry point)
PANDA_ENV_IDS = {
    "ikgym/Panda-v0": ("ikgym.envs.panda:make_kinematic", "ikgym.envs.panda:make_kinematic_vector"),
    "ikgym/Panda-Dynamics-v0": ("ikgym.envs.panda:make_dynamic",
                                "ikgym.envs.panda:make_dynamic_vector"),
}
