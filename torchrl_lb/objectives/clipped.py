"""The TD(0) target clamped to the range the values are known to lie in: the HER reference's ``clip_return``."""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from torchrl.objectives.value import TD0Estimator

__all__ = ["ClippedTDEstimator"]


class ClippedTDEstimator(TD0Estimator):
    """A :class:`~torchrl.objectives.value.TD0Estimator` whose target is clamped to ``[value_min, value_max]``.

    With rewards in ``[r_min, r_max]`` every value lies in ``[r_min, r_max] / (1 - gamma)``, and a target outside
    that range is an error of the critic, which bootstrapping would otherwise carry on. OpenAI's HER
    implementation (Plappert et al., 2018, whose settings the paper's goal tasks follow) clamps the DDPG target
    to ``[-1 / (1 - gamma), 0]`` for -1/0 rewards (its ``clip_return``); this is that clamp for any TorchRL loss
    that computes its target through :meth:`value_estimate`. ``None`` leaves a side open, and with both ``None``
    the target is exactly TD(0)'s.

    :class:`~torchrl_lb.LowerBoundedTDEstimator` is one of these: the bound ``f`` applies to the clamped target,
    ``max(f, clamp(y))``, and :func:`~torchrl_lb.lower_bound` keeps the range of the estimator it replaces.

    Keyword Args:
        gamma (float): the discount.
        value_network: as for :class:`~torchrl.objectives.value.TD0Estimator`.
        value_min (float, optional): the lowest target. Defaults to ``None`` (no lower clamp).
        value_max (float, optional): the highest target. Defaults to ``None`` (no upper clamp).
        **kwargs: the other :class:`~torchrl.objectives.value.TD0Estimator` arguments.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl_lb.objectives import ClippedTDEstimator
        >>> est = ClippedTDEstimator(gamma=0.9, value_network=None, value_min=-10.0, value_max=0.0)
        >>> td = TensorDict({"next": {"reward": -torch.ones(2, 1), "done": torch.zeros(2, 1, dtype=torch.bool),
        ...     "terminated": torch.zeros(2, 1, dtype=torch.bool)}}, [2])
        >>> est.value_estimate(td, next_value=torch.tensor([[-20.0], [-5.0]])).squeeze(-1)
        tensor([-10.0000,  -5.5000])
    """

    def __init__(
        self,
        *,
        gamma: float | torch.Tensor,
        value_network,
        value_min: float | None = None,
        value_max: float | None = None,
        **kwargs,
    ) -> None:
        for name, value in (("value_min", value_min), ("value_max", value_max)):
            if value is not None and not math.isfinite(float(value)):
                raise ValueError(f"{name} must be a finite number or None, got {value}.")
        if value_min is not None and value_max is not None and not float(value_min) < float(value_max):
            raise ValueError(f"value_min must be below value_max, got [{value_min}, {value_max}].")
        super().__init__(gamma=gamma, value_network=value_network, **kwargs)
        self.value_min = None if value_min is None else float(value_min)
        self.value_max = None if value_max is None else float(value_max)

    @property
    def clips(self) -> bool:
        """Whether the target is clamped on either side."""
        return self.value_min is not None or self.value_max is not None

    def value_estimate(
        self,
        tensordict: TensorDictBase,
        target_params: TensorDictBase | None = None,
        next_value: torch.Tensor | None = None,
        **kwargs,
    ) -> torch.Tensor:
        target = super().value_estimate(tensordict, target_params=target_params, next_value=next_value, **kwargs)
        if not self.clips:
            return target
        return target.clamp(min=self.value_min, max=self.value_max)
