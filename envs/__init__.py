"""Gymnasium environments: importing this module registers the ``ikgym/`` ids.

>>> import gymnasium as gym
>>> import ikgym.envs
>>> env = gym.make("ikgym/Planar3R-v0", inverse="ej", task="cycle")
>>> envs = gym.make_vec("ikgym/Planar3R-v0", num_envs=1024, vectorization_mode="vector_entry_point")
"""

from gymnasium.envs.registration import register, registry

from .base import ArmEnv
from .config import Integrator, Reward, Scenario
from .core import BACKENDS
from .dynamic import DynamicEnv
from .inverse_choice import INVERSES, Inverse, InverseChoice, make_inverse, ritz_map_for
from .kinematic import KinematicEnv
from .panda import PANDA_ENV_IDS
from .policies import ZeroPolicy, baseline_policy
from .tasks import DYNAMIC_TASKS, KINEMATIC_TASKS, TASKS
from .vector import ArmVectorEnv, DynamicVectorEnv, KinematicVectorEnv

_KIN = ("ikgym.envs.kinematic:KinematicEnv", "ikgym.envs.vector:KinematicVectorEnv")
_DYN = ("ikgym.envs.dynamic:DynamicEnv", "ikgym.envs.vector:DynamicVectorEnv")
ENV_IDS = {  # id_robot: robot= under another robot's id is refused, not silently obeyed
    "ikgym/Planar3R-v0": (_KIN, {"robot": "planar3r", "id_robot": "planar3r"}),
    "ikgym/Puma560-v0": (_KIN, {"robot": "puma560", "id_robot": "puma560"}),
    "ikgym/Planar3R-Dynamics-v0": (_DYN, {"robot": "planar3r", "id_robot": "planar3r"}),
    "ikgym/Puma560-Dynamics-v0": (_DYN, {"robot": "puma560", "id_robot": "puma560"}),
}

#: what gym.make gives every id unless told otherwise: the first step never waits for numba's
#: compiler (numpy until the kernel is compiled in the background, see ikgym.envs.jit)
MAKE_DEFAULTS = {"kernel": "auto"}
for _id, ((_entry, _vector), _kwargs) in ENV_IDS.items():
    if _id not in registry:
        # episodes end by the task's own truncation at T (its length depends on the task)
        register(id=_id, entry_point=_entry, vector_entry_point=_vector,
                 kwargs={**MAKE_DEFAULTS, **_kwargs}, disable_env_checker=False)
for _id, (_entry, _vector) in PANDA_ENV_IDS.items():  # the Panda's (robots extra)
    if _id not in registry:
        register(id=_id, entry_point=_entry, vector_entry_point=_vector,
                 kwargs=dict(MAKE_DEFAULTS), disable_env_checker=False)

__all__ = [
    "BACKENDS", "DYNAMIC_TASKS", "ENV_IDS", "INVERSES", "KINEMATIC_TASKS", "PANDA_ENV_IDS",
    "TASKS", "ArmEnv",
    "ArmVectorEnv", "DynamicEnv", "DynamicVectorEnv", "Integrator", "Inverse", "InverseChoice",
    "KinematicEnv", "KinematicVectorEnv", "Reward", "Scenario", "ZeroPolicy", "baseline_policy",
    "make_inverse", "ritz_map_for",
]
