"""Pioneer 2dx Push and PushReach: gymnasium goal environments, registered on import.

``gymnasium.make("PioneerPush-v0", backend="pybullet")`` picks the physics (``"mujoco"`` by default).
"""

import gymnasium as gym

from torchrl_lb.envs.pioneer.spec import SPEC, PioneerSpec
from torchrl_lb.envs.pioneer.task import DISTANCE_THRESHOLD, PioneerEnv

__all__ = ["PioneerEnv", "PioneerSpec", "SPEC", "DISTANCE_THRESHOLD"]

_ENTRY = "torchrl_lb.envs.pioneer.task:PioneerEnv"
if "PioneerPush-v0" not in gym.registry:
    gym.register("PioneerPush-v0", entry_point=_ENTRY, max_episode_steps=100, kwargs={"reach": False})
if "PioneerPushReach-v0" not in gym.registry:
    gym.register("PioneerPushReach-v0", entry_point=_ENTRY, max_episode_steps=200, kwargs={"reach": True})
