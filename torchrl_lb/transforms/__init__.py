"""Replay-buffer transforms that make lower bounds at write time."""
from torchrl_lb.transforms.return_to_go import DiscountedReturnToGo

__all__ = ["DiscountedReturnToGo"]
