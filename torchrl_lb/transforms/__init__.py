"""Replay-buffer transforms: lower bounds made at write time, and the storage layout they need."""

from torchrl_lb.transforms.multi_step import (
    N_STEP_TERMINATED_KEY,
    ResettableMultiStep,
    FlattenBatch,
    KeepNextTermination,
    multi_step_transforms,
)
from torchrl_lb.transforms.return_to_go import DiscountedReturnToGo

__all__ = [
    "DiscountedReturnToGo",
    "FlattenBatch",
    "KeepNextTermination",
    "N_STEP_TERMINATED_KEY",
    "ResettableMultiStep",
    "multi_step_transforms",
]
