"""Optimality tightening (He et al., 2016): penalise ``Q`` outside n-step bounds, next to the TD loss.

Unlike value target lower bounding, the bounds constrain the value itself through a second loss,
``coef * (relu(L - Q)^2 + relu(Q - U)^2)``, and they bootstrap from the target network, so they are not true
bounds (paper, Appendix A.5.2). The estimator leaves the loss's one-step target unchanged and records the
bounds of the batch it last saw; :func:`value_bound_penalty` turns them into the extra loss.
"""

from __future__ import annotations

from typing import Callable

import torch
from tensordict import TensorDictBase
from torchrl.objectives.value import TD0Estimator

from torchrl_lb.objectives.traces import as_slices, tightening_bounds

__all__ = ["OptimalityTighteningEstimator", "value_bound_penalty"]


class OptimalityTighteningEstimator(TD0Estimator):
    """The loss's one-step target, plus He et al.'s lower and upper bounds of each row's ``Q(s_t, a_t)`` from the
    2 to ``n_steps + 1`` transitions after and before it (their ``K``; see
    :func:`~torchrl_lb.objectives.traces.tightening_bounds`).

    After each :meth:`value_estimate` call, :attr:`bounds` holds ``(lower, upper)`` for that batch, shaped like the
    target and detached; the trainer adds ``value_bound_penalty(Q, *estimator.bounds, coef)``. The batch must be
    whole slices of ``slice_len`` transitions (:class:`~torchrl.data.replay_buffers.SliceSampler`); use
    ``slice_len = 2 * n_steps + 3`` for full context at the middle row.

    Keyword Args:
        gamma (float): the discount. value_network: as for :class:`~torchrl.objectives.value.TD0Estimator`.
        n_steps (int): their ``K``: the bounds use the 2- to ``K + 1``-step returns ahead and back (the paper's 4).
        slice_len (int): transitions per slice.
        taken_value (callable): ``td -> Q'(s, a)``, the target critic at the stored actions (for the upper bound).
    """

    diagnostics_prefix = "tightening"  # where the trainer logs :attr:`diagnostics`

    def __init__(
        self,
        *,
        gamma: float,
        value_network,
        n_steps: int,
        slice_len: int,
        taken_value: Callable[[TensorDictBase], torch.Tensor],
        **kwargs,
    ) -> None:
        if n_steps < 1:
            raise ValueError(f"n_steps must be positive, got {n_steps}.")
        super().__init__(gamma=gamma, value_network=value_network, **kwargs)
        self.n_steps, self.slice_len, self.taken_value = int(n_steps), int(slice_len), taken_value
        self.bounds: tuple[torch.Tensor, torch.Tensor] | None = None
        self.diagnostics: dict[str, torch.Tensor] = {}

    def value_estimate(
        self,
        tensordict: TensorDictBase,
        target_params: TensorDictBase | None = None,
        next_value: torch.Tensor | None = None,
        **kwargs,
    ) -> torch.Tensor:
        if next_value is None:
            next_value = self._next_value(tensordict, target_params, kwargs=kwargs)
        target = super().value_estimate(tensordict, target_params=target_params, next_value=next_value, **kwargs)
        if tensordict.get(self.tensor_keys.steps_to_next_obs, None) is not None:
            raise ValueError(
                "Optimality tightening builds its own n-step returns: do not combine it with MultiStepTransform."
            )
        slices = self.slice_len
        keys = self.tensor_keys
        with torch.no_grad():
            taken = self.taken_value(tensordict).reshape(-1).to(target.dtype)
            lower, upper = tightening_bounds(
                as_slices(tensordict.get(("next", keys.reward)).to(target.dtype), slices),
                as_slices(next_value.detach().to(target.dtype), slices),
                as_slices(taken, slices),
                as_slices(tensordict.get(("next", keys.terminated)), slices),
                as_slices(tensordict.get(("next", keys.done)) | tensordict.get(("next", keys.terminated)), slices),
                float(self.gamma),
                self.n_steps,
            )
        lower, upper = lower.view_as(target), upper.view_as(target)
        self.bounds = (lower, upper)
        finite, lower_finite = torch.isfinite(upper), torch.isfinite(lower)  # (-inf / +inf: a row without that bound)
        self.diagnostics = {
            "frac_lower_bounded": lower_finite.float().mean(),
            "mean_lower": torch.where(lower_finite, lower, 0).sum() / lower_finite.sum().clamp_min(1),
            "frac_upper_bounded": finite.float().mean(),
            "mean_upper": torch.where(finite, upper, 0).sum() / finite.sum().clamp_min(1),
            "frac_lower_above_target": (lower > target.detach()).float().mean(),
        }
        return target


def value_bound_penalty(
    value: torch.Tensor, lower: torch.Tensor | None = None, upper: torch.Tensor | None = None, coef: float = 1.0
) -> torch.Tensor:
    """``coef * mean(relu(lower - Q)^2 + relu(Q - upper)^2)``: a quadratic penalty on ``Q`` outside its bounds.

    ``value`` is ``[C, N]`` (one row per critic of an ensemble) or ``[N]``; the bounds are ``[N]`` (or ``[N, 1]``)
    and may be infinite (no bound). Used by optimality tightening (both bounds) and by the self-imitation-style
    ``q_lb`` method (the lower bound only, with the stored return as ``lower``): there the penalty is zero, and so
    has no gradient, wherever ``Q`` already over-estimates the bound.
    """
    penalty = torch.zeros_like(value)
    if lower is not None:
        lower = lower.reshape(-1).to(value.dtype)
        below = torch.where(torch.isfinite(lower), lower - value, 0.0)
        penalty = penalty + below.clamp_min(0).square()
    if upper is not None:
        upper = upper.reshape(-1).to(value.dtype)
        above = torch.where(torch.isfinite(upper), value - upper, 0.0)
        penalty = penalty + above.clamp_min(0).square()
    return coef * penalty.mean()
