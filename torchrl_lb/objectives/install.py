"""``lower_bound(loss, ...)``: turn a TorchRL off-policy loss into its lower-bounded version in one call."""

from __future__ import annotations

import math
import weakref
from dataclasses import asdict
from typing import Any, Iterator

from tensordict import NestedKey, TensorDictBase, unravel_key
from torchrl.data.replay_buffers import ReplayBuffer
from torchrl.envs.transforms import Compose, MultiStepTransform, Transform
from torchrl.objectives import (
    CQLLoss,
    CrossQLoss,
    DDPGLoss,
    DiscreteCQLLoss,
    DiscreteIQLLoss,
    DiscreteSACLoss,
    DQNLoss,
    IQLLoss,
    LossModule,
    REDQLoss,
    SACLoss,
    TD3BCLoss,
    TD3Loss,
    TQCLoss,
)
from torchrl.objectives.multiagent import QMixerLoss
from torchrl.objectives.value import TD0Estimator

from torchrl_lb._keys import BOUND_KIND_KEY, LOWER_BOUND_KEY
from torchrl_lb.objectives.clipped import ClippedTDEstimator
from torchrl_lb.objectives.estimator import LowerBoundedTDEstimator
from torchrl_lb.transforms.multi_step import KeepNextTermination
from torchrl_lb.transforms.return_to_go import DiscountedReturnToGo

__all__ = ["lower_bound", "install_estimator", "SUPPORTED_LOSSES", "SELECTING_LOSSES"]

#: Losses whose critic target is the TD(0) target ``r + gamma * (1 - terminated) * V'`` computed by
#: ``value_estimator.value_estimate`` (checked on TorchRL 0.14.1). Only these exact classes: a subclass may
#: compute its target differently (:class:`~torchrl.objectives.TQCLoss` subclasses ``SACLoss``).
SUPPORTED_LOSSES = (
    DQNLoss,
    DDPGLoss,
    TD3Loss,
    SACLoss,
    DiscreteSACLoss,
    CrossQLoss,
    REDQLoss,
    TD3BCLoss,
    CQLLoss,
    DiscreteCQLLoss,
    IQLLoss,
    DiscreteIQLLoss,
    QMixerLoss,
)

#: Supported losses that pass ``value_estimate`` only ``"next"``, the actor's inputs and the action of their
#: batch (``tensordict.select("next", *actor_in_keys, action)``): a bound at the root never reaches their
#: target, so it is read under ``"next"``, where :func:`lower_bound` copies it before each forward.
SELECTING_LOSSES = (REDQLoss, IQLLoss, DiscreteIQLLoss)

#: Losses that compute their target through ``value_estimate`` but whose target is not one TD(0) value.
REFUSED_LOSSES = {
    TQCLoss: (
        "its target is a set of quantile atoms of a truncated return distribution, not an expected return: a "
        "lower bound f of the expected return is not a lower bound of each quantile (under a stochastic policy "
        "the lower quantiles sit below the mean), so max(f, z_i) would raise them and bias the mean upward"
    ),
}

# TD0Estimator settings carried over from the estimator being replaced.
_ESTIMATOR_SETTINGS = (
    "differentiable",
    "shifted",
    "average_rewards",
    "skip_existing",
    "deactivate_vmap",
    "value_chunk_size",
    "num_chunks",
    "value_chunk_dim",
    "shifted_budget",
    "group_key",
)


def lower_bound(
    loss: LossModule,
    bounds: ReplayBuffer | Transform | None = None,
    *,
    alpha: float = 1.0,
    bound_key: NestedKey | None = None,
) -> LossModule:
    """Installs a :class:`LowerBoundedTDEstimator` into ``loss`` and returns the loss.

    The new estimator keeps the loss's discount, tensor keys, value-network wiring and target clamp (the range
    of a :class:`~torchrl_lb.objectives.ClippedTDEstimator`, if the loss has one: the bound applies to the
    clamped target); the pitfalls of ``make_value_estimator`` with an instance are handled here. Call it after any
    ``loss.make_value_estimator(gamma=...)``: that call replaces whatever estimator was installed.

    The losses it accepts are those of :data:`SUPPORTED_LOSSES`, each of whose critic regresses onto
    ``r + gamma * (1 - terminated) * V'``: ``DQNLoss``, ``DDPGLoss``, ``TD3Loss``, ``SACLoss``,
    ``DiscreteSACLoss``, ``CrossQLoss``, ``REDQLoss``, ``TD3BCLoss``, ``CQLLoss`` (the conservative regulariser
    is left as it is), ``DiscreteCQLLoss``, ``IQLLoss`` and ``DiscreteIQLLoss`` (the Q target ``r + gamma *
    V(s')`` is bounded, ``V`` the expectile value network, which IQL keeps without a target copy; the
    expectile value loss has no TD target and is left as it is) and the
    multi-agent ``QMixerLoss`` (the team's mixed value: the bound is one per transition, shaped like the
    global reward). Exact classes only: a subclass may compute its target differently. ``TQCLoss`` is refused:
    a bound of the expected return is not a bound of each of its quantile atoms.

    ``REDQLoss``, ``IQLLoss`` and ``DiscreteIQLLoss`` (:data:`SELECTING_LOSSES`) keep only ``"next"``, the
    actor's inputs and the action of the batch before computing the target. For them the estimator reads the
    bound under ``("next", bound_key)``, and a forward pre-hook registered on the loss copies it there from
    ``bound_key`` on each call (``"next"`` is also where TorchRL keeps the reward); a bound key already under
    ``"next"`` is read as it is. Call the loss itself: its sub-losses (``qvalue_loss``) skip the hook, and then
    find no bound (a warning, or an error if ``bounds`` makes bounds). These losses also drop
    ``steps_to_next_obs``, so a buffer with a ``MultiStepTransform`` is refused for them.

    Args:
        loss: one of :data:`SUPPORTED_LOSSES`, using TD(0) targets.
        bounds: the replay buffer (or its transform) that writes the bounds. Every transform in it that has a
            discount (``DiscountedReturnToGo``, ``MultiStepTransform``), and the buffer itself if it makes bounds
            (``HindsightReplayBuffer``), must use the loss's; the loss must read the reward and termination
            keys the bounds were made with (n-step: the termination flag
            :class:`~torchrl_lb.transforms.KeepNextTermination` gathers) and their done key (or the termination
            key as its done, as TorchRL's Atari recipe does), and must not standardise rewards
            (``average_rewards``); the bound key must be the one its bound-making transforms write; the buffer's
            writer must be the one :meth:`~torchrl_lb.DiscountedReturnToGo.attach` installed, and no sample-time
            transform may rewrite the reward or drop the bound. A mismatch raises, since it would bound a
            different objective or nothing at all. The estimator checks the keys and the discount again on
            every call (:attr:`LowerBoundedTDEstimator.made_with`). If it makes bounds, a batch without one
            raises.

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
    _check_supported(loss)
    current = loss.value_estimator
    if type(current) not in (TD0Estimator, ClippedTDEstimator, LowerBoundedTDEstimator):
        raise TypeError(
            f"lower_bound bounds TD(0) targets, but {type(loss).__name__} uses {type(current).__name__}. "
            "Use loss.make_value_estimator(ValueEstimators.TD0, ...) first (n-step returns compose through "
            "MultiStepTransform)."
        )
    gamma = float(current.gamma)
    if current.average_rewards:
        raise ValueError(
            f"{type(loss).__name__}'s value estimator standardises the rewards of each batch (average_rewards=True), "
            "so its target is not in the units of a return the buffer can bound. Use average_rewards=False."
        )
    transforms = list(_transforms_of(bounds))
    for transform in transforms:
        if isinstance(transform, DiscountedReturnToGo) and (isinstance(bounds, ReplayBuffer) or transform.writer):
            transform.check_buffer()  # attached, with its writer, and no sample-time reward rewrite
    _check_discounts(gamma, transforms)
    bound_key = _bound_key(bound_key, transforms)
    kind_key = next((t.bound_kind_key for t in transforms if hasattr(t, "bound_kind_key")), BOUND_KIND_KEY)
    makes_bounds = any(hasattr(t, "bound_key") for t in transforms)
    sources = {"lower_bound": unravel_key(bound_key), "lower_bound_kind": unravel_key(kind_key)}
    read = dict(sources)
    if type(loss) in SELECTING_LOSSES:
        if any(isinstance(t, MultiStepTransform) for t in transforms):
            raise ValueError(
                f"{type(loss).__name__} drops steps_to_next_obs with the rest of the batch before its target, so "
                "on MultiStepTransform batches it discounts V' by gamma instead of gamma ** n: the bound would be "
                "mixed into a wrong target. Use one-step transitions with this loss."
            )
        read = {name: _under_next(key) for name, key in sources.items()}
    install_estimator(loss, LowerBoundedTDEstimator, alpha=alpha, require_bound=makes_bounds, keys=read)
    made_with = _made_with(gamma, transforms)
    if made_with is not None:
        loss.value_estimator.made_with = made_with
        loss.value_estimator._check_made_with()  # the keys the loss reads now
    moved = {sources[name]: read[name] for name in sources if read[name] != sources[name]}
    previous = _COPY_HOOKS.pop(loss, None)
    if previous is not None:  # one copy hook per loss: a re-install replaces it
        previous.remove()
    if moved:
        _COPY_HOOKS[loss] = loss.register_forward_pre_hook(_BoundUnderNext(loss.value_estimator, moved))
    return loss


# The copy hook of each selecting loss, to replace it on a second lower_bound (weak keys: it dies with the loss).
_COPY_HOOKS: "weakref.WeakKeyDictionary[LossModule, Any]" = weakref.WeakKeyDictionary()


class _BoundUnderNext:
    """Forward pre-hook of a :data:`SELECTING_LOSSES` loss: copies the bound (and its kind) of the batch under
    ``"next"``, which the loss keeps, before the loss selects the keys of its target. In place, like the loss's
    own writes (``td_error``), so that the batch stays the one the loss writes its priorities into."""

    def __init__(self, estimator: LowerBoundedTDEstimator, keys: dict[NestedKey, NestedKey]) -> None:
        self.estimator = estimator
        self.keys = keys

    def __call__(self, loss: LossModule, args: tuple) -> None:
        if loss.value_estimator is not self.estimator:  # replaced since (make_value_estimator): inert
            return None
        data = args[0] if args else None  # TorchRL losses take the batch positionally
        if isinstance(data, TensorDictBase):
            for source, dest in self.keys.items():
                value = data.get(source, None)
                if value is not None:
                    data.set(dest, value)
        return None


def _under_next(key: NestedKey) -> NestedKey:
    key = unravel_key(key)
    if isinstance(key, tuple):
        return key if key[0] == "next" else ("next", *key)
    return ("next", key)


def _check_supported(loss: LossModule) -> None:
    cls = type(loss)
    names = ", ".join(supported.__name__ for supported in SUPPORTED_LOSSES)
    if cls in REFUSED_LOSSES:
        raise TypeError(f"lower_bound does not apply to {cls.__name__}: {REFUSED_LOSSES[cls]}. It supports {names}.")
    if cls in SUPPORTED_LOSSES:
        return
    parent = next((supported for supported in SUPPORTED_LOSSES if isinstance(loss, supported)), None)
    if parent is not None:
        raise TypeError(
            f"lower_bound supports {names}, not their subclasses: {cls.__name__} subclasses {parent.__name__} "
            "and may compute its target differently (TQCLoss subclasses SACLoss with a quantile target)."
        )
    raise TypeError(
        f"lower_bound supports {names}; got {cls.__name__}, whose target is not known to be a TD(0) target "
        "r + gamma * (1 - terminated) * V' computed by value_estimator.value_estimate."
    )


def install_estimator(
    loss: LossModule, estimator_class: type[TD0Estimator], *, keys: dict | None = None, **kwargs
) -> LossModule:
    """Replaces ``loss``'s TD(0) estimator by an ``estimator_class`` (a :class:`TD0Estimator` subclass) built with
    ``kwargs``, keeping the discount, the value-network wiring, the settings and the tensor keys of the one it
    replaces (the pitfalls of ``make_value_estimator`` with an instance, REFERENCE section 2), and its target
    clamp (:class:`~torchrl_lb.objectives.ClippedTDEstimator`) if ``estimator_class`` is one. An
    ``estimator_class`` that cannot clamp its target does not replace one that clamps: it would drop the clamp
    silently. ``keys`` sets the new estimator's extra keys; ``kwargs`` override what is kept."""
    current = loss.value_estimator
    if type(current) not in (TD0Estimator, ClippedTDEstimator) and not isinstance(current, estimator_class):
        raise TypeError(
            f"{estimator_class.__name__} replaces a TD(0) estimator, but {type(loss).__name__} uses "
            f"{type(current).__name__}. Use loss.make_value_estimator(ValueEstimators.TD0, ...) first."
        )
    kept = {}
    if isinstance(current, ClippedTDEstimator):
        if issubclass(estimator_class, ClippedTDEstimator):
            kept = {"value_min": current.value_min, "value_max": current.value_max}
        elif current.clips:
            raise TypeError(
                f"{type(loss).__name__}'s target is clamped to [{current.value_min}, {current.value_max}] "
                f"(ClippedTDEstimator), which {estimator_class.__name__} does not do: installing it would drop "
                "the clamp. Build the loss without the clamp to use this estimator."
            )
    estimator = estimator_class(
        gamma=float(current.gamma),
        value_network=current.value_network,
        device=current.gamma.device,
        **{name: getattr(current, name) for name in _ESTIMATOR_SETTINGS},
        **{**kept, **kwargs},
    )
    estimator.set_keys(**{**asdict(current.tensor_keys), **(keys or {})})
    loss.make_value_estimator(estimator)
    return loss


def _bound_key(requested: NestedKey | None, transforms: list[Transform]) -> NestedKey:
    written = {unravel_key(t.bound_key) for t in transforms if hasattr(t, "bound_key")}
    if requested is None:
        if len(written) > 1:
            raise ValueError(
                f"The buffer's transforms write bounds under several keys {sorted(written)}: pass bound_key."
            )
        return written.pop() if written else LOWER_BOUND_KEY
    if written and unravel_key(requested) not in written:
        raise ValueError(
            f"bound_key={requested!r} but the buffer's transforms write {sorted(written)}: the loss would never "
            "see a bound."
        )
    return requested


def _made_with(gamma: float, transforms: list[Transform]) -> dict[str, Any] | None:
    """The discount and the keys (relative to ``"next"``) a loss must read to be bounded by ``transforms``'
    bounds: the reward, done and termination keys of every bound maker (the n-step termination flag
    :class:`KeepNextTermination` gathers from its termination key is allowed too); ``None`` if none makes
    bounds."""
    makers = [t for t in transforms if hasattr(t, "bound_key") and hasattr(t, "terminated_key")]
    if not makers:
        return None
    allowed: dict[str, set] = {}
    for maker in makers:
        # The loss's done may be the bound's termination (TorchRL's Atari recipe ends both at a life loss): the
        # TD(0) target reads only the termination, and a done that is a termination ends no return early.
        keys = {
            "reward": {maker.reward_key},
            "done": {maker.done_key, maker.terminated_key},
            "terminated": {maker.terminated_key},
        }
        keys["terminated"] |= {
            _under_next(t.out_key)
            for t in transforms
            if isinstance(t, KeepNextTermination) and _under_next(t.terminated_key) == unravel_key(maker.terminated_key)
        }
        for name, full in keys.items():
            relative = {_relative_to_next(key, maker, name) for key in full}
            allowed[name] = relative if name not in allowed else allowed[name] & relative
    for name, keys in allowed.items():
        if not keys:
            raise ValueError(
                f"The buffer's bound makers read their {name} from different keys: no loss can read "
                "the one all their bounds were made with."
            )
    return {"gamma": float(next(t.gamma for t in makers)), **{name: tuple(keys) for name, keys in allowed.items()}}


def _relative_to_next(key: NestedKey, maker: Any, name: str) -> NestedKey:
    """``("next", *rest)`` as the ``rest`` a TorchRL value estimator names it (it reads ``("next", key)``)."""
    key = unravel_key(key)
    if not isinstance(key, tuple) or key[0] != "next" or len(key) < 2:
        raise ValueError(
            f"{type(maker).__name__} reads its {name} from {key!r}, outside 'next', where TorchRL's losses never "
            "read it: no loss target can be bounded by its bounds."
        )
    return key[1] if len(key) == 2 else key[1:]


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
