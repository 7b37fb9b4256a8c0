"""A tiny goal task that reports ``info["is_success"]``, to test the trainer's success-rate path."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

ENV_ID = "LineReach-v0"


class LineReach(gym.Env):
    """Walk left (0) or right (1) on positions 0..length; reaching ``length`` succeeds and terminates.

    Reward -1 a step and 0 on success, as in the goal tasks; truncated by gymnasium's TimeLimit. Like Fetch,
    ``is_success`` is a numpy float (TorchRL's info reader needs numpy values).
    """

    def __init__(self, length: int = 5) -> None:
        self.length = length
        self.observation_space = gym.spaces.Box(0.0, float(length), shape=(1,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(2)
        self.position = 0

    def _obs(self) -> np.ndarray:
        return np.array([self.position], dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.position = 0
        return self._obs(), {"is_success": np.float32(0.0)}

    def step(self, action):
        self.position = int(np.clip(self.position + (1 if int(action) == 1 else -1), 0, self.length))
        success = self.position == self.length
        return self._obs(), 0.0 if success else -1.0, success, False, {"is_success": np.float32(success)}


if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point=LineReach, max_episode_steps=20)
