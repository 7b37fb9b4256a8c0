"""Replay-buffer transforms: lower bounds made at write time, and the storage layout they need."""
from torchrl_lb.transforms.batch import FlattenBatch
from torchrl_lb.transforms.return_to_go import DiscountedReturnToGo

__all__ = ["DiscountedReturnToGo", "FlattenBatch"]
