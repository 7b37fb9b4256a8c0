"""The lower-bounded TD(0) target, ``y <- (1 - alpha) * y + alpha * max(f, y)`` (paper, Eq. 5 and 6)."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, fields
from typing import Any

import torch
from tensordict import NestedKey, TensorDictBase, unravel_key
from torchrl.objectives.value import TD0Estimator

from torchrl_lb._keys import BOUND_KIND_KEY, BOUND_KIND_NAMES, LOWER_BOUND_KEY
from torchrl_lb._rounding import round_down_to
from torchrl_lb.objectives.clipped import ClippedTDEstimator

__all__ = ["LowerBoundedTDEstimator"]


class LowerBoundedTDEstimator(ClippedTDEstimator):
    """A :class:`~torchrl.objectives.value.TD0Estimator` whose target is lower bounded by a stored bound ``f``.

    The one-step target ``y = r + gamma * (1 - terminated) * V'`` (``gamma ** steps_to_next_obs`` on
    :class:`~torchrl.envs.MultiStepTransform` batches) becomes ``(1 - alpha) * y + alpha * max(f, y)``, with
    ``f`` read from the ``lower_bound`` key of the batch. A missing key (warned about once), or ``f = -inf``,
    leaves ``y`` exactly unchanged. With ``value_min`` or ``value_max`` (:class:`ClippedTDEstimator`, the HER
    reference's target clamp) ``y`` is the clamped target. The TorchRL losses of
    :data:`torchrl_lb.objectives.SUPPORTED_LOSSES` compute their target through :meth:`value_estimate`, so
    installing this estimator (see :func:`torchrl_lb.lower_bound`, which also handles the losses that drop the
    bound's key first) is all a loss needs.

    The bound must have the target's shape (the reward's), up to one trailing singleton dim: one bound per
    target entry. Any other shape raises rather than broadcasts (a per-agent bound against a team's mixed
    value, one bound against a vector of quantile atoms).

    Each call records diagnostics in :attr:`diagnostics` (detached 0-dim tensors, no device sync):
    ``frac_bound_higher`` (share of the batch where ``f > y``: the paper's "fraction of experience with a
    higher value target"), ``frac_bounded`` (share with a finite bound), ``mean_bound`` (over bounded
    transitions), ``mean_target_before`` and ``mean_target_after``. When the batch says which bound each row
    carries (``lower_bound_kind``, written by :class:`~torchrl_lb.data.HindsightReplayBuffer`), also
    ``frac_return_bound_higher`` and ``frac_goal_bound_higher``: the share of the batch where that kind of
    bound exceeds the target (the paper's Figures 5 and 7).

    A bound of ``NaN`` or ``+inf`` would make the loss NaN whatever ``alpha`` is: each batch is checked (one
    reduction and a host sync) and such a batch raises. Under ``torch.compile`` the estimator has no graph break:
    such bounds are dropped (``-inf``) instead and counted in ``diagnostics["frac_invalid_bound"]``, which the
    caller checks outside the graph, and the keys and discount are those :func:`~torchrl_lb.lower_bound`
    checked eagerly. A bound in another floating dtype than the target's is
    converted toward ``-inf``, so that it never rises (float32 to bfloat16, float16 to bfloat16, ...).

    :func:`~torchrl_lb.lower_bound` records what the buffer's bounds were made with (:attr:`made_with`: the
    discount, and the reward, done and termination keys the loss must read). Each call compares them with the
    estimator's own, so that a later ``loss.set_keys(terminated=...)``, or a ``loss.to(torch.bfloat16)`` that
    rounds the discount (0.99 becomes 0.98828125), is refused rather than bounding another objective.

    Keyword Args:
        gamma (float): the discount.
        value_network: as for :class:`~torchrl.objectives.value.TD0Estimator`.
        alpha (float): the mixing weight in ``[0, 1]``; ``1`` (default) is the plain ``max(f, y)``.
        require_bound (bool): raise, rather than warn, when a batch has no bound (set by
            :func:`torchrl_lb.lower_bound` when the buffer it is given makes bounds). Defaults to ``False``.
        value_min, value_max (float, optional): clamp ``y`` to this range before bounding it
            (:class:`ClippedTDEstimator`). Default to ``None``: no clamp.
        **kwargs: the other :class:`~torchrl.objectives.value.TD0Estimator` arguments.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl_lb import LowerBoundedTDEstimator
        >>> est = LowerBoundedTDEstimator(gamma=0.9, value_network=None)
        >>> td = TensorDict({"lower_bound": torch.tensor([[5.0], [-float("inf")]]),
        ...     "next": {"reward": torch.ones(2, 1), "done": torch.zeros(2, 1, dtype=torch.bool),
        ...              "terminated": torch.zeros(2, 1, dtype=torch.bool)}}, [2])
        >>> est.value_estimate(td, next_value=torch.ones(2, 1)).squeeze(-1)
        tensor([5.0000, 1.9000])
    """

    @dataclass
    class _AcceptedKeys(TD0Estimator._AcceptedKeys):
        """Adds ``lower_bound``: where the bound ``f`` is read. Defaults to :data:`torchrl_lb.LOWER_BOUND_KEY`."""

        lower_bound: NestedKey = LOWER_BOUND_KEY
        lower_bound_kind: NestedKey = BOUND_KIND_KEY

    # ``ValueEstimatorBase.set_keys`` accepts only names in ``_AcceptedKeys.__dict__``, which holds a
    # dataclass's own fields, not inherited ones: mirror the inherited defaults there.
    for _field in fields(TD0Estimator._AcceptedKeys):
        setattr(_AcceptedKeys, _field.name, _field.default)
    del _field

    default_keys = _AcceptedKeys

    def __init__(
        self, *, gamma: float | torch.Tensor, value_network, alpha: float = 1.0, require_bound: bool = False, **kwargs
    ) -> None:
        alpha = float(alpha)
        if not 0.0 <= alpha <= 1.0:
            raise ValueError(f"alpha must be in [0, 1], got {alpha}.")
        gamma_value = float(gamma)
        if not 0.0 <= gamma_value < 1.0:
            raise ValueError(f"gamma must be in [0, 1), got {gamma_value}.")
        super().__init__(gamma=gamma, value_network=value_network, **kwargs)
        self.alpha = alpha
        self.require_bound = bool(require_bound)
        self.diagnostics: dict[str, torch.Tensor] = {}
        self._warned_missing = False
        #: What the bounds were made with (set by :func:`~torchrl_lb.lower_bound`): ``gamma``, and for each of
        #: ``reward``, ``done`` and ``terminated`` the keys (relative to ``"next"``) the estimator may read.
        self.made_with: dict[str, Any] | None = None
        self._checked: tuple | None = None  # the keys and discount dtype last found to match made_with

    def value_estimate(
        self,
        tensordict: TensorDictBase,
        target_params: TensorDictBase | None = None,
        next_value: torch.Tensor | None = None,
        **kwargs,
    ) -> torch.Tensor:
        self._check_made_with()
        target = super().value_estimate(tensordict, target_params=target_params, next_value=next_value, **kwargs)
        bound = tensordict.get(self.tensor_keys.lower_bound, None)
        if bound is None:
            if self.require_bound:
                raise KeyError(
                    f"LowerBoundedTDEstimator: the replay buffer writes bounds, but the batch the target is computed "
                    f"on has none under {self.tensor_keys.lower_bound!r}: a sample-time transform (ExcludeTransform, "
                    "SelectTransform, ...) or the sampling code dropped it, or a sub-loss was called directly "
                    "(lower_bound copies the bound under 'next' when a REDQ or IQL loss itself is called). Keep that "
                    "key in the sampled batch."
                )
            if not self._warned_missing:
                self._warned_missing = True
                warnings.warn(
                    f"LowerBoundedTDEstimator: no {self.tensor_keys.lower_bound!r} in the batch, so the target is "
                    "not bounded. Does the replay buffer have a bound-making transform?",
                    stacklevel=2,
                )
            self.diagnostics = {}
            return target
        bound = round_down_to(_shaped_like(bound, target, self.tensor_keys.lower_bound), target.dtype)
        valid = bound < torch.inf  # NaN or +inf: the loss would be NaN, whatever alpha
        if not torch.compiler.is_compiling() and not bool(valid.all()):
            raise ValueError(
                f"LowerBoundedTDEstimator: the batch carries NaN or +inf bounds under {self.tensor_keys.lower_bound!r} "
                "(no lower bound of a finite value can be +inf; -inf means 'no bound'). Check what writes them."
            )
        # Compiled, the check above would break the graph (a host sync): such a bound is dropped instead, and
        # counted in diagnostics["frac_invalid_bound"] for the caller to refuse.
        bound = torch.where(valid, bound, -torch.inf)
        bounded_target = torch.maximum(bound, target)
        if self.alpha != 1.0:
            # lerp is exact at both ends: (y, y, a) -> y and (y, m, 1) -> m.
            bounded_target = torch.lerp(target, bounded_target, self.alpha)
        self.diagnostics = self._diagnose(bound.detach(), target.detach(), bounded_target.detach())
        if torch.compiler.is_compiling():  # (eagerly, an invalid bound has raised)
            self.diagnostics["frac_invalid_bound"] = (~valid).float().mean()
        kind = tensordict.get(self.tensor_keys.lower_bound_kind, None)
        if kind is not None:
            higher = bound.detach() > target.detach()
            kind = _shaped_like(kind, target, self.tensor_keys.lower_bound_kind)
            for code, name in BOUND_KIND_NAMES.items():
                self.diagnostics[f"frac_{name}_bound_higher"] = (higher & (kind == code)).float().mean()
        return bounded_target

    def _check_made_with(self) -> None:
        """Refuses keys or a discount that are no longer those the bounds were made with (cheap: the keys are
        compared each call, the discount once per dtype)."""
        if self.made_with is None:
            return
        keys = self.tensor_keys
        current = (keys.reward, keys.done, keys.terminated, self.gamma.dtype)
        if current == self._checked or torch.compiler.is_compiling():
            return  # (lower_bound checked it in eager mode; the discount's value would be a host sync here)
        for name in ("reward", "done", "terminated"):
            key, allowed = unravel_key(getattr(keys, name)), self.made_with[name]
            if key not in allowed:
                raise ValueError(
                    f"LowerBoundedTDEstimator: the loss reads its {name} from ('next', {key!r}), but the stored bounds "
                    f"were made with {' or '.join(map(repr, allowed))}: the bound would be the return of another "
                    f"objective. Use the same key for both (loss.set_keys({name}=...), or the bound-making transform's "
                    f"{name}_key)."
                )
        gamma, made = float(self.gamma), self.made_with["gamma"]
        if not math.isclose(gamma, made, rel_tol=1e-6):
            raise ValueError(
                f"LowerBoundedTDEstimator: the loss now discounts with gamma={gamma} ({self.gamma.dtype}), but the "
                f"bounds were made with gamma={made}: a {self.gamma.dtype} copy of the discount bounds another "
                "objective. Keep the value estimator in float32 or float64 (cast the networks only)."
            )
        self._checked = current

    @staticmethod
    def _diagnose(bound: torch.Tensor, before: torch.Tensor, after: torch.Tensor) -> dict[str, torch.Tensor]:
        finite = torch.isfinite(bound)
        num_bounded = finite.sum()
        return {
            "frac_bound_higher": (bound > before).float().mean(),
            "frac_bounded": finite.float().mean(),
            "mean_bound": torch.where(finite, bound, 0).sum() / num_bounded.clamp_min(1),
            "mean_target_before": before.mean(),
            "mean_target_after": after.mean(),
        }


def _shaped_like(value: torch.Tensor, target: torch.Tensor, key: NestedKey) -> torch.Tensor:
    """``value`` with ``target``'s shape, which it must have up to a trailing singleton dim: never broadcast."""
    if value.shape == target.shape:
        return value
    if value.shape == target.shape[:-1] and target.shape[-1:] == (1,):
        return value.unsqueeze(-1)
    if value.shape[:-1] == target.shape and value.shape[-1:] == (1,):
        return value.squeeze(-1)
    raise ValueError(
        f"LowerBoundedTDEstimator: {key!r} has shape {tuple(value.shape)}, but the target it bounds has shape "
        f"{tuple(target.shape)} (the reward's): it must be shaped like the target, up to a trailing singleton "
        "dim, one bound per target entry. A team's mixed value (QMixerLoss) takes one bound per transition, "
        "shaped like the global reward, not one per agent."
    )
