"""Replay buffers that make bounds at sample time."""
from torchrl_lb.data.hindsight import HindsightReplayBuffer, goal_distance_bound

__all__ = ["HindsightReplayBuffer", "goal_distance_bound"]
