"""Replay-buffer parts that make bounds: the return-to-go writer (write time) and hindsight relabelling
(sample time)."""

from torchrl_lb.data.hindsight import HindsightReplayBuffer, goal_distance_bound
from torchrl_lb.data.writers import ReturnToGoWriter, TensorDictReturnToGoWriter

__all__ = ["HindsightReplayBuffer", "ReturnToGoWriter", "TensorDictReturnToGoWriter", "goal_distance_bound"]
