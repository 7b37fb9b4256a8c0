"""Episodic goal tasks: terminate when the goal is reached, truncate (without terminating) at the time limit.

Gymnasium-robotics' Fetch tasks never terminate: an episode runs its 50 steps even after success. The paper's
episodic variant (Sections 5.1.2, 5.4) ends the episode at the first success, which is what makes an
empirical return (and the hindsight goal bound) meaningful: after termination the value is exactly 0.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["EpisodicGoalWrapper"]


class EpisodicGoalWrapper(gym.Wrapper):
    """Terminates a goal env's episode when ``info["is_success"]`` is set; time limits still truncate.

    ``is_success`` is also put into the reset ``info`` (as ``0.0``), so TorchRL's info reader sees the key
    from the first step on. Rewards, observations and ``compute_reward`` are the wrapped env's.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        if not hasattr(env.unwrapped, "compute_reward"):
            raise TypeError(f"{env.spec.id if env.spec else env} is not a goal env (no compute_reward).")

    def reset(self, **kwargs) -> tuple[Any, dict]:
        obs, info = self.env.reset(**kwargs)
        info = dict(info)
        info.setdefault("is_success", np.float32(0.0))
        return obs, info

    def step(self, action) -> tuple[Any, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        success = bool(info.get("is_success", False))
        # A success on the time limit's last step is a termination, not a truncation.
        return obs, reward, terminated or success, truncated and not success, info
