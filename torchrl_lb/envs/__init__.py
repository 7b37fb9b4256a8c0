"""Environments and env wrappers the ecosystem lacks."""

from torchrl_lb.envs.episodic import EpisodicGoalWrapper

__all__ = ["EpisodicGoalWrapper"]
