"""lower_bound(loss, ...): what it accepts, what it refuses, and the gamma check against the buffer."""
import pytest
from loss_factories import GAMMA, make_ddpg, make_dqn, make_sac
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs import Compose, MultiStepTransform
from torchrl.objectives import ClipPPOLoss, ValueEstimators
from torchrl.objectives.tqc import TQCLoss

from torchrl_lb import DiscountedReturnToGo, LowerBoundedTDEstimator, lower_bound


def test_returns_loss_and_is_idempotent():
    loss = make_dqn()
    loss.make_value_estimator(gamma=GAMMA)
    assert lower_bound(loss, alpha=0.5) is loss
    lower_bound(loss, alpha=0.7)
    assert isinstance(loss.value_estimator, LowerBoundedTDEstimator)
    assert loss.value_estimator.alpha == 0.7


def test_gamma_checked_against_replay_buffer_and_transforms():
    loss = make_ddpg()
    loss.make_value_estimator(gamma=GAMMA)
    good = DiscountedReturnToGo(GAMMA).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    lower_bound(loss, good)
    bad = DiscountedReturnToGo(0.99).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    with pytest.raises(ValueError, match="gamma=0.99"):
        lower_bound(loss, bad)
    not_attached = ReplayBuffer(storage=LazyTensorStorage(10), transform=DiscountedReturnToGo(GAMMA))
    with pytest.raises(RuntimeError, match=r"\.attach\(rb\)"):
        lower_bound(loss, not_attached)
    with pytest.raises(ValueError, match="MultiStepTransform"):
        lower_bound(loss, Compose(DiscountedReturnToGo(GAMMA), MultiStepTransform(3, 0.5)))
    with pytest.raises(TypeError, match="bounds must be"):
        lower_bound(loss, "not a buffer")


def test_alpha_checked():
    loss = make_sac()
    loss.make_value_estimator(gamma=GAMMA)
    with pytest.raises(ValueError, match="alpha"):
        lower_bound(loss, alpha=2.0)


def test_unsupported_losses_raise_type_error():
    actor = TensorDictModule(nn.Linear(3, 2), ["observation"], ["logits"])
    critic = TensorDictModule(nn.Linear(3, 1), ["observation"], ["state_value"])
    with pytest.raises(TypeError, match="ClipPPOLoss"):
        lower_bound(ClipPPOLoss(actor, critic))
    tqc = TQCLoss.__new__(TQCLoss)  # a SACLoss subclass with its own quantile target
    with pytest.raises(TypeError, match="TQCLoss"):
        lower_bound(tqc)


def test_non_td0_estimator_raises_type_error():
    loss = make_ddpg()
    loss.make_value_estimator(ValueEstimators.TD1, gamma=GAMMA)
    with pytest.raises(TypeError, match="TD\\(0\\)"):
        lower_bound(loss)


def test_bound_key_follows_the_buffer_and_mismatch_raises():
    loss = make_ddpg()
    loss.make_value_estimator(gamma=GAMMA)
    rb = DiscountedReturnToGo(GAMMA, bound_key="f").attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    lower_bound(loss, rb)
    assert loss.value_estimator.tensor_keys.lower_bound == "f"
    with pytest.raises(ValueError, match="never see a bound"):
        lower_bound(loss, rb, bound_key="lower_bound")


def test_hindsight_buffer_discount_and_key_are_checked():
    from torchrl.data import LazyTensorStorage

    from torchrl_lb.data import HindsightReplayBuffer

    def reward_fn(achieved, desired):
        return -((achieved - desired).norm(dim=-1) > 0.05).float()

    rb = HindsightReplayBuffer(reward_fn, 0.98, goal_bound=True, storage=LazyTensorStorage(10))
    loss = make_dqn()
    loss.make_value_estimator(gamma=0.9)
    with pytest.raises(ValueError, match="gamma=0.98"):
        lower_bound(loss, rb)
    loss.make_value_estimator(gamma=0.98)
    with pytest.raises(ValueError, match="bound_key"):
        lower_bound(loss, rb, bound_key="other")
    assert lower_bound(loss, rb).value_estimator.tensor_keys.lower_bound == "lower_bound"


def test_a_buffer_that_makes_bounds_makes_them_required():
    loss = make_ddpg()
    loss.make_value_estimator(gamma=GAMMA)
    assert not lower_bound(loss).value_estimator.require_bound
    rb = DiscountedReturnToGo(GAMMA).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    assert lower_bound(loss, rb).value_estimator.require_bound
