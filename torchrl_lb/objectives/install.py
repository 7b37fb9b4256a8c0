"""``lower_bound(loss, ...)``: turn a TorchRL off-policy loss into its lower-bounded version in one call."""
from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any, Iterator

from tensordict import NestedKey, unravel_key
from torchrl.data.replay_buffers import ReplayBuffer
from torchrl.envs.transforms import Compose, Transform
from torchrl.objectives import DDPGLoss, DiscreteSACLoss, DQNLoss, LossModule, SACLoss, TD3Loss
from torchrl.objectives.value import TD0Estimator

from torchrl_lb._keys import LOWER_BOUND_KEY
from torchrl_lb.objectives.estimator import LowerBoundedTDEstimator
from torchrl_lb.transforms.return_to_go import DiscountedReturnToGo

__all__ = ["lower_bound", "install_estimator", "SUPPORTED_LOSSES"]

#: Losses whose critic target goes through ``value_estimator.value_estimate`` (checked on TorchRL 0.14).
SUPPORTED_LOSSES = (DQNLoss, DDPGLoss, TD3Loss, SACLoss, DiscreteSACLoss)

# TD0Estimator settings carried over from the estimator being replaced.
_ESTIMATOR_SETTINGS = (
    "differentiable", "shifted", "average_rewards", "skip_existing", "deactivate_vmap",
    "value_chunk_size", "num_chunks", "value_chunk_dim", "shifted_budget", "group_key",
)


def lower_bound(
    loss: LossModule,
    bounds: ReplayBuffer | Transform | None = None,
    *,
    alpha: float = 1.0,
    bound_key: NestedKey | None = None,
) -> LossModule:
    """Installs a :class:`LowerBoundedTDEstimator` into ``loss`` and returns the loss.

    The new estimator keeps the loss's discount, tensor keys and value-network wiring (the pitfalls of
    ``make_value_estimator`` with an instance are handled here). Call it after any
    ``loss.make_value_estimator(gamma=...)``: that call replaces whatever estimator was installed.

    Args:
        loss: a ``DQNLoss``, ``DDPGLoss``, ``TD3Loss``, ``SACLoss`` or ``DiscreteSACLoss`` using TD(0) targets.
        bounds: the replay buffer (or its transform) that writes the bounds. Every transform in it that has a
            discount (``DiscountedReturnToGo``, ``MultiStepTransform``), and the buffer itself if it makes bounds
            (``HindsightReplayBuffer``), must use the loss's, and the bound key
            must be the one its bound-making transforms write; a mismatch raises, since it would bound a
            different objective or nothing at all. If it makes bounds, a batch without one raises.

    Keyword Args:
        alpha (float): mixing weight of Eq. 6, in ``[0, 1]``. Defaults to ``1``: ``y <- max(f, y)``.
        bound_key (NestedKey): where the batch carries ``f``. Defaults to the key the transforms in ``bounds``
            write, else :data:`torchrl_lb.LOWER_BOUND_KEY`.

    Examples:
        >>> from torch import nn
        >>> from torchrl.objectives import DQNLoss
        >>> from torchrl_lb import lower_bound
        >>> loss = DQNLoss(nn.Linear(3, 2), action_space="one-hot", delay_value=True)
        >>> loss.make_value_estimator(gamma=0.99)
        >>> type(lower_bound(loss).value_estimator).__name__
        'LowerBoundedTDEstimator'
    """
    if type(loss) not in SUPPORTED_LOSSES:
        names = ", ".join(cls.__name__ for cls in SUPPORTED_LOSSES)
        raise TypeError(
            f"lower_bound supports {names}; got {type(loss).__name__}, whose target is not known to go "
            "through value_estimator.value_estimate."
        )
    current = loss.value_estimator
    if type(current) not in (TD0Estimator, LowerBoundedTDEstimator):
        raise TypeError(
            f"lower_bound bounds TD(0) targets, but {type(loss).__name__} uses {type(current).__name__}. "
            "Use loss.make_value_estimator(ValueEstimators.TD0, ...) first (n-step returns compose through "
            "MultiStepTransform)."
        )
    gamma = float(current.gamma)
    transforms = list(_transforms_of(bounds))
    if isinstance(bounds, ReplayBuffer):
        for transform in transforms:
            if isinstance(transform, DiscountedReturnToGo) and transform.writer is None:
                raise RuntimeError(transform.NOT_ATTACHED_ERR)
    _check_discounts(gamma, transforms)
    bound_key = _bound_key(bound_key, transforms)
    makes_bounds = any(hasattr(t, "bound_key") for t in transforms)
    install_estimator(loss, LowerBoundedTDEstimator, alpha=alpha, require_bound=makes_bounds,
                      keys={"lower_bound": bound_key})
    return loss


def install_estimator(loss: LossModule, estimator_class: type[TD0Estimator], *, keys: dict | None = None,
                      **kwargs) -> LossModule:
    """Replaces ``loss``'s TD(0) estimator by an ``estimator_class`` (a :class:`TD0Estimator` subclass) built with
    ``kwargs``, keeping the discount, the value-network wiring, the settings and the tensor keys of the one it
    replaces (the pitfalls of ``make_value_estimator`` with an instance, REFERENCE section 2). ``keys`` sets the
    new estimator's extra keys."""
    current = loss.value_estimator
    if type(current) is not TD0Estimator and not isinstance(current, estimator_class):
        raise TypeError(
            f"{estimator_class.__name__} replaces a TD(0) estimator, but {type(loss).__name__} uses "
            f"{type(current).__name__}. Use loss.make_value_estimator(ValueEstimators.TD0, ...) first."
        )
    estimator = estimator_class(
        gamma=float(current.gamma),
        value_network=current.value_network,
        device=current.gamma.device,
        **{name: getattr(current, name) for name in _ESTIMATOR_SETTINGS},
        **kwargs,
    )
    estimator.set_keys(**{**asdict(current.tensor_keys), **(keys or {})})
    loss.make_value_estimator(estimator)
    return loss


def _bound_key(requested: NestedKey | None, transforms: list[Transform]) -> NestedKey:
    written = {unravel_key(t.bound_key) for t in transforms if hasattr(t, "bound_key")}
    if requested is None:
        if len(written) > 1:
            raise ValueError(f"The buffer's transforms write bounds under several keys {sorted(written)}: pass bound_key.")
        return written.pop() if written else LOWER_BOUND_KEY
    if written and unravel_key(requested) not in written:
        raise ValueError(
            f"bound_key={requested!r} but the buffer's transforms write {sorted(written)}: the loss would never "
            "see a bound."
        )
    return requested


def _check_discounts(gamma: float, transforms: list[Transform]) -> None:
    for transform in transforms:
        other = getattr(transform, "gamma", None)
        if other is not None and not math.isclose(float(other), gamma, rel_tol=1e-6):
            raise ValueError(
                f"{type(transform).__name__} uses gamma={float(other)} but the loss uses gamma={gamma}: "
                "the stored bound would not bound the loss's value. Use one discount for both."
            )


def _transforms_of(bounds: Any) -> Iterator[Transform]:
    if bounds is None:
        return
    if isinstance(bounds, ReplayBuffer):
        if hasattr(bounds, "gamma") and hasattr(bounds, "bound_key"):
            yield bounds  # a buffer that makes bounds itself (HindsightReplayBuffer)
        bounds = bounds.transform
    if isinstance(bounds, Compose):
        for child in bounds.transforms:
            yield from _transforms_of(child)
    elif isinstance(bounds, Transform):
        yield bounds
    elif bounds is not None:
        raise TypeError(f"bounds must be a replay buffer or a transform, got {type(bounds).__name__}.")
