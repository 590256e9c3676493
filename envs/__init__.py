"""Gymnasium environments: importing this module registers the ``ikgym/`` ids.

>>> import gymnasium as gym
>>> import ikgym.envs
>>> env = gym.make("ikgym/Planar3R-v0", inverse="ej", task="cycle")
"""

from gymnasium.envs.registration import register, registry

from .dynamic import BACKENDS, DynamicEnv
from .inverse_choice import INVERSES, InverseChoice
from .kinematic import KinematicEnv
from .policies import ZeroPolicy, baseline_policy
from .scenarios_panda import PANDA_ENV_IDS
from .tasks import TASKS

ENV_IDS = {
    "ikgym/Planar3R-v0": ("ikgym.envs.kinematic:KinematicEnv", {"robot": "planar3r"}),
    "ikgym/Puma560-v0": ("ikgym.envs.kinematic:KinematicEnv", {"robot": "puma560"}),
    "ikgym/Planar3R-Dynamics-v0": ("ikgym.envs.dynamic:DynamicEnv", {"robot": "planar3r"}),
    "ikgym/Puma560-Dynamics-v0": ("ikgym.envs.dynamic:DynamicEnv", {"robot": "puma560"}),
}

for _id, (_entry, _kwargs) in ENV_IDS.items():
    if _id not in registry:
        # episodes end by the task's own truncation at T (its length depends on the task)
        register(id=_id, entry_point=_entry, kwargs=_kwargs, disable_env_checker=False)
for _id, _entry in PANDA_ENV_IDS.items():  # the Panda's (robots extra), apart from ENV_IDS
    if _id not in registry:
        register(id=_id, entry_point=_entry, disable_env_checker=False)

__all__ = [
    "BACKENDS", "ENV_IDS", "INVERSES", "PANDA_ENV_IDS", "TASKS", "DynamicEnv", "InverseChoice",
    "KinematicEnv", "ZeroPolicy", "baseline_policy",
]
