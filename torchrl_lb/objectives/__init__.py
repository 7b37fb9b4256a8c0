"""Where bounds are used: the lower-bounded TD target and its installation into TorchRL losses."""
from torchrl_lb.objectives.estimator import LowerBoundedTDEstimator
from torchrl_lb.objectives.install import SUPPORTED_LOSSES, lower_bound

__all__ = ["LowerBoundedTDEstimator", "SUPPORTED_LOSSES", "lower_bound"]
