"""The Retrace target (Munos et al., 2016) for TorchRL's off-policy losses, on sampled sub-trajectories."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Callable

import torch
from tensordict import NestedKey, TensorDictBase
from torchrl.objectives.value import TD0Estimator

from torchrl_lb.objectives.traces import as_slices, retrace_targets

__all__ = ["RetraceEstimator", "BEHAVIOUR_LOG_PROB_KEY"]

#: Where the collecting policy's log-probability of the action it took is stored (``log mu(a_t | s_t)``).
BEHAVIOUR_LOG_PROB_KEY = "behaviour_log_prob"


class RetraceEstimator(TD0Estimator):
    """Retrace targets ``Q_t = y_t + gamma c_{t+1} (Q_{t+1} - Q'(s_{t+1}, a_{t+1}))`` for every row of a batch of
    sub-trajectories, with truncated importance weights ``c = lambda * min(1, pi(a | s) / mu(a | s))``.

    ``y_t`` is the loss's own one-step target (``r + gamma (1 - terminated) V'``: the max for DQN, the twin-min for
    TD3, the soft value for SAC), so the estimator fits every loss that computes its target through
    :meth:`value_estimate`. Two things the loss does not compute come from callables given by the caller:
    ``taken_value(td)``, the target critic at the stored actions ``Q'(s_t, a_t)``, and ``log_prob(td)``, the target
    policy's ``log pi(a_t | s_t)``. ``log mu`` is read from ``behaviour_log_prob`` (stored at collection); if the
    batch has none, ``mu = 1`` is assumed, which gives the still-safe tree-backup traces ``c = lambda * pi``
    (exact for a deterministic target policy such as DQN's greedy one).

    The batch must be ``B`` whole slices of ``slice_len`` transitions, flattened, as
    :class:`~torchrl.data.replay_buffers.SliceSampler` (``strict_length=True``) samples them; its ``done`` flag
    at each slice end (the sampler's ``truncated``) stops the trace there.

    Keyword Args:
        gamma (float): the discount. value_network: as for :class:`~torchrl.objectives.value.TD0Estimator`.
        lmbda (float): the trace decay, in ``[0, 1]``. ``0`` gives back the one-step target.
        slice_len (int): transitions per slice.
        taken_value (callable): ``td -> Q'(s, a)`` for the stored actions, shape ``[N]`` or ``[N, 1]``.
        log_prob (callable): ``td -> log pi(a | s)`` for the stored actions, shape ``[N]`` or ``[N, 1]``.

    Records ``diagnostics``: ``mean_trace`` and the mean targets before and after the correction.
    """

    @dataclass
    class _AcceptedKeys(TD0Estimator._AcceptedKeys):
        """Adds ``behaviour_log_prob``: ``log mu(a_t | s_t)``, written at collection."""

        behaviour_log_prob: NestedKey = BEHAVIOUR_LOG_PROB_KEY

    for _field in fields(TD0Estimator._AcceptedKeys):  # see LowerBoundedTDEstimator: set_keys needs them here
        setattr(_AcceptedKeys, _field.name, _field.default)
    del _field

    diagnostics_prefix = "retrace"  # where the trainer logs :attr:`diagnostics`
    default_keys = _AcceptedKeys

    def __init__(
        self,
        *,
        gamma: float,
        value_network,
        lmbda: float,
        slice_len: int,
        taken_value: Callable[[TensorDictBase], torch.Tensor],
        log_prob: Callable[[TensorDictBase], torch.Tensor],
        **kwargs,
    ) -> None:
        if not 0.0 <= lmbda <= 1.0:
            raise ValueError(f"lmbda must be in [0, 1], got {lmbda}.")
        if slice_len < 1:
            raise ValueError(f"slice_len must be positive, got {slice_len}.")
        super().__init__(gamma=gamma, value_network=value_network, **kwargs)
        self.lmbda, self.slice_len = float(lmbda), int(slice_len)
        self.taken_value, self.log_prob = taken_value, log_prob
        self.diagnostics: dict[str, torch.Tensor] = {}

    def value_estimate(
        self,
        tensordict: TensorDictBase,
        target_params: TensorDictBase | None = None,
        next_value: torch.Tensor | None = None,
        **kwargs,
    ) -> torch.Tensor:
        target = super().value_estimate(tensordict, target_params=target_params, next_value=next_value, **kwargs)
        with torch.no_grad():
            traces = self.traces(tensordict)
            taken = self.taken_value(tensordict).reshape(-1).to(target.dtype)
        gamma = self.gamma.to(target.device)
        steps = tensordict.get(self.tensor_keys.steps_to_next_obs, None)
        if steps is not None:
            gamma = gamma ** steps.view_as(target)
        gamma = gamma.expand_as(target)
        done = self._ends(tensordict).view_as(target)
        slices = self.slice_len
        retrace = retrace_targets(
            as_slices(target, slices),
            as_slices(taken, slices),
            as_slices(traces, slices),
            as_slices(gamma, slices),
            as_slices(done, slices),
        ).view_as(target)
        self.diagnostics = {
            "mean_trace": traces.mean().detach(),
            "mean_target_before": target.mean().detach(),
            "mean_target_after": retrace.mean().detach(),
        }
        return retrace

    def _ends(self, tensordict: TensorDictBase) -> torch.Tensor:
        """Where the next row does not continue a row: ``done`` (slice and episode ends) or ``terminated`` (which
        may be set alone, e.g. Atari's end of life)."""
        keys = self.tensor_keys
        return tensordict.get(("next", keys.done)) | tensordict.get(("next", keys.terminated))

    def traces(self, tensordict: TensorDictBase) -> torch.Tensor:
        """``c_t = lambda * min(1, pi / mu)`` of each row, flat; ``0`` where ``pi`` is 0 or undefined."""
        log_pi = self.log_prob(tensordict).reshape(-1)
        log_mu = tensordict.get(self.tensor_keys.behaviour_log_prob, None)
        log_ratio = log_pi if log_mu is None else log_pi - log_mu.reshape(-1).to(log_pi.dtype)
        ratio = log_ratio.clamp_max(0.0).exp()
        return self.lmbda * torch.nan_to_num(ratio, nan=0.0)
