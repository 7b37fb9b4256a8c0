"""Replay-buffer transforms that make lower bounds at write time."""
from torchrl_lb.transforms.return_to_go import DiscountedReturnToGo, discounted_suffix_sum

__all__ = ["DiscountedReturnToGo", "discounted_suffix_sum"]
