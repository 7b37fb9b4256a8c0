"""torchrl-lb: value target lower bounding for TorchRL.

Two lines turn an off-policy TorchRL pipeline into its lower-bounded version::

    DiscountedReturnToGo(gamma=0.99).attach(rb)             # bounds made at write time
    lower_bound(loss, rb)                                   # y <- max(f, r + gamma * Q'(s', a'))
"""

from __future__ import annotations

from torchrl_lb._keys import LOWER_BOUND_KEY
from torchrl_lb.objectives import LowerBoundedTDEstimator, lower_bound
from torchrl_lb.transforms import DiscountedReturnToGo

__all__ = [
    "LOWER_BOUND_KEY",
    "DiscountedReturnToGo",
    "LowerBoundedTDEstimator",
    "lower_bound",
]
