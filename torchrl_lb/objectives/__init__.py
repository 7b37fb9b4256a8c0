"""Where bounds are used: the lower-bounded TD target (of the TD(0) target, clamped if asked) and its installation
into TorchRL losses; and the related multi-step estimators the paper compares against (Retrace, optimality
tightening)."""

from torchrl_lb.objectives.clipped import ClippedTDEstimator
from torchrl_lb.objectives.estimator import LowerBoundedTDEstimator
from torchrl_lb.objectives.install import SELECTING_LOSSES, SUPPORTED_LOSSES, install_estimator, lower_bound
from torchrl_lb.objectives.retrace import BEHAVIOUR_LOG_PROB_KEY, RetraceEstimator
from torchrl_lb.objectives.tightening import OptimalityTighteningEstimator, value_bound_penalty

__all__ = [
    "BEHAVIOUR_LOG_PROB_KEY",
    "ClippedTDEstimator",
    "LowerBoundedTDEstimator",
    "OptimalityTighteningEstimator",
    "RetraceEstimator",
    "SELECTING_LOSSES",
    "SUPPORTED_LOSSES",
    "install_estimator",
    "lower_bound",
    "value_bound_penalty",
]
