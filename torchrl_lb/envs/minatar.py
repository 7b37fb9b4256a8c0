"""MinAtar (Young & Tian, 2019), the field's CPU-scale stand-in for Atari, as gymnasium envs with channel-first
float observations.

MinAtar is an optional extra (``pip install -e ".[minatar]"``; MinAtar is GPL-3.0, used here, not copied). Its
ids, ``MinAtar/<Game>-v1`` (the minimal action set), are registered by :func:`register`, which importing this
module runs (``env.gym_module: torchrl_lb.envs.minatar``). :func:`make` builds one, its ``10x10xC`` boolean frames
turned into ``Cx10x10`` float32 for a convolutional network. MinAtar's sticky actions (``sticky_action_prob``,
0.1 by default) make every game stochastic; with them off, Breakout is deterministic after reset, while
Seaquest, Space Invaders, Asterix and Freeway still draw spawns, bullets or speeds from the env's random state.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

__all__ = ["GAMES", "ChannelsFirstFloat", "STICKY_ACTION_DEFAULT", "make", "register"]

#: MinAtar's games, by gymnasium id suffix.
GAMES = ("Asterix", "Breakout", "Freeway", "Seaquest", "SpaceInvaders")

#: MinAtar's own default probability of repeating the previous action.
STICKY_ACTION_DEFAULT = 0.1


class ChannelsFirstFloat(gym.ObservationWrapper):
    """``H x W x C`` boolean frames as ``C x H x W`` float32 in {0, 1}."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        height, width, channels = env.observation_space.shape
        self.observation_space = gym.spaces.Box(0.0, 1.0, (channels, height, width), np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.moveaxis(observation, -1, 0), dtype=np.float32)


def register() -> None:
    """Registers MinAtar's gymnasium ids (``MinAtar/Breakout-v1``, ...), once."""
    if "MinAtar/Breakout-v1" in gym.registry:
        return
    try:
        from minatar.gym import register_envs
    except ImportError as error:
        raise ImportError('MinAtar is not installed: pip install -e ".[minatar]"') from error
    register_envs()


def make(name: str, **kwargs) -> gym.Env:
    """The MinAtar env ``name`` (``MinAtar/<Game>-v1``) with channel-first float frames; ``kwargs`` go to
    MinAtar's ``Environment`` (``sticky_action_prob``, ``difficulty_ramping``)."""
    register()
    return ChannelsFirstFloat(gym.make(name, **kwargs))


register()
